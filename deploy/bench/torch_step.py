#!/usr/bin/python3
"""PyTorch reference for `laof bench nn`'s width-1/4 training steps (issue 16). Not part of CI.

Builds the same LAPO / LAOF stage-1 models as compute/methods/latent_action_model.cpp at the
PROCGEN shapes scaled to width 1/4 (IMPALA (16,32,32) with 256 features, U-Net base 8, VQ-EMA
latent 2 x 16 x 4 = 128 with 64 codes per codebook) layer by layer, and times
forward + backward + global-norm clipping (2.0) + AdamW (lr 3e-4, weight decay 0.01) steps at
batch 32 on 2 threads (torch.set_num_threads(2)) with random frames in [-0.5, 0.5].

  /usr/bin/python3 deploy/bench/torch_step.py one --method laof --image 64   one model, one JSON line
  /usr/bin/python3 deploy/bench/torch_step.py all --laof build/release/client/laof
      every model of the table, each in its own process (so peak_rss_mib is that model's),
      then laof's figure for the same model, also in its own process
      (`laof bench nn --quick --only train --threads 2 --figures <method>/0.25/<image>/32`),
      then one JSON line per model with both and a Markdown table.

Peak memory: peak_rss_mib is the process's ru_maxrss (resource.getrusage), which includes
importing torch (rss_before_steps_mib is the resident set after import and model build, so
the rise is what the steps add). The parameter count is printed next to laof's ("params" of
its JSON line); `all` fails when they differ.

Differences from laof that do not change the work: the broadcast latent of the U-Nets' first
convolution is materialised (concat(state, z expanded to S x S)), as LAPO's code does; batch
norm sees the batch of 32 (laof's 2 micro-shards of 16 each); no dead-code restart (off in
these figures); the learning-rate schedule is constant.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time


def build(method, image, torch):
    nn = torch.nn
    F = torch.nn.functional

    class Residual(nn.Module):  # x + conv1(relu(conv0(relu(x)))), conv0 c->h, conv1 h->c
        def __init__(self, c, h):
            super().__init__()
            self.conv0 = nn.Conv2d(c, h, 3, 1, 1)
            self.conv1 = nn.Conv2d(h, c, 3, 1, 1)

        def forward(self, x):
            return x + self.conv1(F.relu(self.conv0(F.relu(x))))

    class ImpalaStage(nn.Module):  # conv3x3 -> maxpool 3 s2 p1 -> res -> res
        def __init__(self, cin, cout):
            super().__init__()
            self.conv = nn.Conv2d(cin, cout, 3, 1, 1)
            self.res0 = Residual(cout, cout)
            self.res1 = Residual(cout, cout)

        def forward(self, x):
            return self.res1(self.res0(F.max_pool2d(self.conv(x), 3, 2, 1)))

    class Impala(nn.Module):
        def __init__(self, cin, channels, size, features):
            super().__init__()
            stages, c, s = [], cin, size
            for ch in channels:
                stages.append(ImpalaStage(c, ch))
                c, s = ch, (s + 1) // 2
            self.stages = nn.ModuleList(stages)
            self.fc = nn.Linear(c * s * s, features)

        def forward(self, x):
            for st in self.stages:
                x = st(x)
            return F.relu(self.fc(F.relu(torch.flatten(x, 1))))

    class Down(nn.Module):  # relu(maxpool2(res(bn(conv3x3(x)))))
        def __init__(self, cin, cout):
            super().__init__()
            self.conv = nn.Conv2d(cin, cout, 3, 1, 1)
            self.bn = nn.BatchNorm2d(cout)
            self.res = Residual(cout, cout // 2)

        def forward(self, x):
            return F.relu(F.max_pool2d(self.res(self.bn(self.conv(x))), 2, 2))

    class Up(nn.Module):  # relu(res(bn(convT2x2(x))))
        def __init__(self, cin, cout):
            super().__init__()
            self.conv = nn.ConvTranspose2d(cin, cout, 2, 2)
            self.bn = nn.BatchNorm2d(cout)
            self.res = Residual(cout, cout // 2)

        def forward(self, x):
            return F.relu(self.res(self.bn(self.conv(x))))

    class UNet(nn.Module):  # compute/nn/blocks/unet.h
        def __init__(self, in_ch, latent, base, size):
            super().__init__()
            levels = size.bit_length() - 1
            self.in_ch, self.size = in_ch, size
            widths, c, down = [], in_ch + latent, []
            for i in range(levels - 1):
                down.append(Down(c, base << i))
                widths.append(base << i)
                c = base << i
            self.down = nn.ModuleList(down)
            bott = base << (levels - 1)
            self.bottleneck = nn.Conv2d(c, bott, 2, 1, 0)
            up, x_ch = [], bott
            for i in range(levels):
                incoming = latent if i == 0 else widths[levels - 1 - i]
                out = base if i == levels - 1 else widths[levels - 2 - i]
                up.append(Up(x_ch + incoming, out))
                x_ch = out
            self.up = nn.ModuleList(up)
            self.final_conv = nn.Conv2d(base + in_ch, base, 3, 1, 1)
            self.final_res = Residual(base, base // 2)
            self.out_conv = nn.Conv2d(base, 3, 1, 1, 0)

        def forward(self, state, z):
            n, s = z.shape[0], self.size
            zb = z.view(n, -1, 1, 1).expand(n, z.shape[1], s, s)
            x = torch.cat([state, zb], 1) if self.in_ch > 0 else zb
            skips = []
            for d in self.down:
                x = d(x)
                skips.append(x)
            x = self.up[0](torch.cat([self.bottleneck(x), z.view(n, -1, 1, 1)], 1))
            for i in range(1, len(self.up)):
                x = self.up[i](torch.cat([x, skips[len(skips) - i]], 1))
            if self.in_ch > 0:
                x = torch.cat([x, state], 1)
            x = self.out_conv(F.relu(self.final_res(self.final_conv(x))))
            return torch.tanh(x) * 0.5

    class VqEma(nn.Module):  # compute/nn/latent/vq_ema.h; codebook as buffers, no gradient
        def __init__(self, G=2, M=64, D=16, L=4, decay=0.999, eps=1e-5, commitment=0.05):
            super().__init__()
            self.G, self.M, self.D, self.L = G, M, D, L
            self.decay, self.eps, self.commitment = decay, eps, commitment
            e = (torch.rand(G, M, D) * 2 - 1) * (5.0 / M)
            self.register_buffer("embedding", e)
            self.register_buffer("ema_weight", e.clone())
            self.register_buffer("ema_count", torch.zeros(G, M))

        def forward(self, z):
            n = z.shape[0]
            v = z.view(n, self.G, self.D, self.L).permute(1, 0, 3, 2).reshape(self.G, -1, self.D)
            with torch.no_grad():
                idx = torch.cdist(v, self.embedding).argmin(-1)  # [G, n*L]
                q = torch.stack([self.embedding[g][idx[g]] for g in range(self.G)])
                if self.training:
                    onehot = F.one_hot(idx, self.M).float()  # [G, n*L, M]
                    counts = onehot.sum(1)
                    sums = torch.einsum("gnm,gnd->gmd", onehot, v)
                    d = self.decay
                    self.ema_count.mul_(d).add_(counts, alpha=1 - d)
                    tot = self.ema_count.sum(1, keepdim=True)
                    c = (self.ema_count + self.eps) / (tot + self.M * self.eps) * tot
                    self.ema_count.copy_(c)
                    self.ema_weight.mul_(d).add_(sums, alpha=1 - d)
                    self.embedding.copy_(self.ema_weight / c.unsqueeze(-1).clamp_min(1e-12))
            q = q.view(self.G, n, self.L, self.D).permute(1, 0, 3, 2).reshape(n, -1)
            loss = self.commitment * F.mse_loss(z, q)
            return z + (q - z).detach(), loss

    class Model(nn.Module):
        def __init__(self):
            super().__init__()
            base, latent = 8, 128
            self.idm = Impala(6, (16, 32, 32), image, 256)
            self.head = nn.Linear(256, latent)
            self.vq = VqEma()
            self.fdm = UNet(3, latent, base, image)
            self.flow = UNet(0, latent, base, image) if method == "laof" else None

        def forward(self, ot, ot1, flow):
            z, vq_loss = self.vq(self.head(self.idm(torch.cat([ot, ot1], 1))))
            loss = F.mse_loss(self.fdm(ot, z), ot1) + vq_loss
            if self.flow is not None:
                loss = loss + F.mse_loss(self.flow(None, z), flow)
            return loss

    return Model()


def status_mib(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key):
                return int(line.split()[1]) / 1024.0
    return -1.0


def run_one(args):
    import torch

    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    model = build(args.method, args.image, torch)
    model.train()
    params = sum(p.numel() for p in model.parameters())
    opt = torch.optim.AdamW(model.parameters(), lr=3e-4, weight_decay=0.01)
    shape = (args.batch, 3, args.image, args.image)
    frames = [torch.rand(shape) - 0.5 for _ in range(3)]
    rss0 = status_mib("VmRSS:")

    def step():
        opt.zero_grad(set_to_none=True)
        model(*frames).backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 2.0)
        opt.step()

    step()  # warm-up
    times = []
    for _ in range(args.steps):
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    times.sort()
    med = times[len(times) // 2]
    out = {
        "figure": "torch_train_step", "torch": torch.__version__, "method": args.method,
        "width": 0.25, "image": args.image, "batch": args.batch, "threads": args.threads,
        "params": params, "steps": args.steps, "stat": "median", "s_per_step": round(med, 4),
        "samples_per_s": round(args.batch / med, 2),
        "rss_before_steps_mib": round(rss0),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0),
    }
    print(json.dumps(out), flush=True)


def run_all(args):
    rows = []
    for method in ("lapo", "laof"):
        for image in (32, 64):
            cmd = [sys.executable, os.path.abspath(__file__), "one", "--method", method, "--image",
                   str(image), "--batch", str(args.batch), "--steps", str(args.steps),
                   "--threads", str(args.threads)]
            t = json.loads(subprocess.run(cmd, check=True, capture_output=True,
                                          text=True).stdout.strip().splitlines()[-1])
            lcmd = [args.laof, "bench", "nn", "--quick", "--only", "train", "--threads",
                    str(args.threads), "--figures", f"{method}/0.25/{image}/{args.batch}"]
            lines = subprocess.run(lcmd, check=True, capture_output=True,
                                   text=True).stdout.strip().splitlines()
            l = [json.loads(x) for x in lines if '"figure":"train_step"' in x][0]
            row = {"method": method, "image": image, "batch": args.batch,
                   "params_laof": l["params"], "params_torch": t["params"],
                   "laof_samples_per_s": l["samples_per_s"],
                   "torch_samples_per_s": t["samples_per_s"],
                   "ratio": round(l["samples_per_s"] / t["samples_per_s"], 2),
                   "laof_peak_rss_mib": l["peak_rss_mib"],
                   "laof_step_tensor_peak_mib": l["step_tensor_peak_mib"],
                   "laof_step_vmhwm_mib": l["step_vmhwm_mib"],
                   "torch_peak_rss_mib": t["peak_rss_mib"],
                   "torch_rss_before_steps_mib": t["rss_before_steps_mib"],
                   "laof_fraction_of_sgemm": l["fraction_of_sgemm"], "torch": t["torch"]}
            print(json.dumps(row), flush=True)
            rows.append(row)
    print("\n| step | laof samples/s | PyTorch samples/s | ratio | laof peak RSS MiB (tensor "
          "peak) | PyTorch peak RSS MiB (before steps) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['method'].upper()} width 1/4, {r['image']} px, batch {r['batch']} | "
              f"{r['laof_samples_per_s']} | {r['torch_samples_per_s']} | {r['ratio']}x | "
              f"{r['laof_peak_rss_mib']} ({r['laof_step_tensor_peak_mib']}) | "
              f"{r['torch_peak_rss_mib']} ({r['torch_rss_before_steps_mib']}) |")
    bad = [r for r in rows if r["params_laof"] != r["params_torch"]]
    if bad:
        sys.exit("parameter counts differ: " + json.dumps(bad))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("mode", choices=["one", "all"])
    p.add_argument("--method", choices=["lapo", "laof"], default="laof")
    p.add_argument("--image", type=int, choices=[32, 64], default=64)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--laof", default="build/release/client/laof")
    args = p.parse_args()
    run_one(args) if args.mode == "one" else run_all(args)


if __name__ == "__main__":
    main()
