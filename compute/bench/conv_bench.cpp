#include "bench/conv_bench.h"

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "io/json.h"
#include "nn/kernels/conv.h"

namespace laof::bench {
namespace {

using Clock = std::chrono::steady_clock;
using nn::kernels::Conv2dGeom;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Timing {
  double median, best;  // seconds
};

// Median and best (minimum) steady_clock time of `reps` calls of f after one warm-up call.
template <class F>
Timing time_calls(int reps, F&& f) {
  f();
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    f();
    t.push_back(seconds_since(t0));
  }
  std::sort(t.begin(), t.end());
  const std::size_t m = t.size() / 2;
  return Timing{t.size() % 2 ? t[m] : 0.5 * (t[m - 1] + t[m]), t.front()};
}

std::vector<float> random_vec(std::size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<float> d(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (float& f : v) f = d(rng);
  return v;
}

struct Gemm {
  Eigen::MatrixXf a, b, c;
  explicit Gemm(int n)
      : a(Eigen::MatrixXf::Random(n, n)), b(Eigen::MatrixXf::Random(n, n)), c(n, n) {}
  void run() { c.noalias() = a * b; }
};

struct Rate {
  double median, best;  // GFLOP/s from the median and from the best time
};

Rate rate(double flops, Timing t) {
  return Rate{flops / t.median * 1e-9, flops / t.best * 1e-9};
}

void print_sgemm(std::ostream& out, int n, int threads, Rate r) {
  const io::Json line = {{"figure", "sgemm"},
                         {"n", n},
                         {"threads", threads},
                         {"stat", "median"},
                         {"gflops", io::rounded(r.median, 1)},
                         {"gflops_best", io::rounded(r.best, 1)}};
  out << line.dump() << std::endl;
}

Rate sgemm_gflops(int n, int reps) {
  Gemm g(n);
  return rate(2.0 * n * n * n, time_calls(reps, [&] { g.run(); }));
}

// Two independent GEMMs on two threads at once; aggregate rate of the pair.
Rate sgemm2_gflops(int n, int reps) {
  Gemm g0(n), g1(n);
  const Timing t = time_calls(reps, [&] {
    std::thread th([&] { g1.run(); });
    g0.run();
    th.join();
  });
  return rate(2.0 * 2.0 * n * n * n, t);
}

struct Shape {
  const char* name;
  int n, c_in, h, w, c_out, k, stride, pad;
  int c_img;       // >= 0: broadcast kernel with c_img image channels (rest latent)
  bool transpose;  // conv_transpose2x2 (k/stride/pad ignored)
  bool extra;
};

void bench_shape(std::ostream& out, const Shape& s, int reps, Rate sgemm1) {
  std::mt19937 rng(42);
  double flops = 0.0;
  Timing tf{}, tb{};
  if (s.transpose) {
    const std::size_t xs = static_cast<std::size_t>(s.n) * s.c_in * s.h * s.w;
    const std::size_t ws = static_cast<std::size_t>(s.c_in) * s.c_out * 4;
    const std::size_t ys = static_cast<std::size_t>(s.n) * s.c_out * 4 * s.h * s.w;
    const auto x = random_vec(xs, rng), w = random_vec(ws, rng), b = random_vec(s.c_out, rng);
    const auto dy = random_vec(ys, rng);
    std::vector<float> y(ys), dx(xs), dw(ws), db(static_cast<std::size_t>(s.c_out));
    flops = 2.0 * s.n * s.c_in * s.c_out * 4.0 * s.h * s.w;
    tf = time_calls(reps, [&] {
      nn::kernels::conv_transpose2x2_forward(s.n, s.c_in, s.h, s.w, s.c_out, x.data(), w.data(),
                                             b.data(), y.data());
    });
    tb = time_calls(reps, [&] {
      nn::kernels::conv_transpose2x2_backward(s.n, s.c_in, s.h, s.w, s.c_out, x.data(), w.data(),
                                              dy.data(), dx.data(), dw.data(), db.data());
    });
  } else {
    const Conv2dGeom g{s.n, s.c_in, s.h, s.w, s.c_out, s.k, s.stride, s.pad};
    const std::size_t hw = static_cast<std::size_t>(s.h) * s.w;
    const std::size_t ws = static_cast<std::size_t>(s.c_out) * s.c_in * s.k * s.k;
    const std::size_t ys = static_cast<std::size_t>(s.n) * s.c_out * g.out_h() * g.out_w();
    const int cx = s.c_img >= 0 ? s.c_img : s.c_in;
    const int cz = s.c_in - cx;
    const auto x = random_vec(static_cast<std::size_t>(s.n) * cx * hw, rng);
    const auto z = random_vec(static_cast<std::size_t>(s.n) * cz, rng);
    const auto w = random_vec(ws, rng), b = random_vec(s.c_out, rng);
    const auto dy = random_vec(ys, rng);
    std::vector<float> y(ys), dx(x.size()), dz(z.size()), dw(ws),
        db(static_cast<std::size_t>(s.c_out));
    flops = 2.0 * s.n * s.c_out * g.out_h() * g.out_w() * s.c_in * s.k * s.k;
    if (s.c_img >= 0) {
      tf = time_calls(reps, [&] {
        nn::kernels::conv2d_broadcast_forward(g, cx, x.data(), z.data(), w.data(), b.data(),
                                              y.data());
      });
      tb = time_calls(reps, [&] {
        nn::kernels::conv2d_broadcast_backward(g, cx, x.data(), z.data(), w.data(), dy.data(),
                                               dx.data(), dz.data(), dw.data(), db.data());
      });
    } else {
      tf = time_calls(
          reps, [&] { nn::kernels::conv2d_forward(g, x.data(), w.data(), b.data(), y.data()); });
      tb = time_calls(reps, [&] {
        nn::kernels::conv2d_backward(g, x.data(), w.data(), dy.data(), dx.data(), dw.data(),
                                     db.data());
      });
    }
  }
  const double gf = flops / tf.median * 1e-9, gb = 2.0 * flops / tb.median * 1e-9;
  const double gfb = 3.0 * flops / (tf.median + tb.median) * 1e-9;
  const double gfb_best = 3.0 * flops / (tf.best + tb.best) * 1e-9;
  io::Json line = {{"figure", s.transpose ? "conv_transpose2x2" : "conv"},
                   {"shape", s.name},
                   {"batch", s.n},
                   {"k", s.transpose ? 2 : s.k},
                   {"stride", s.transpose ? 2 : s.stride},
                   {"pad", s.transpose ? 0 : s.pad},
                   {"stat", "median"},
                   {"ms_fwd", io::rounded(tf.median * 1e3, 3)},
                   {"ms_bwd", io::rounded(tb.median * 1e3, 3)},
                   {"gflops_fwd", io::rounded(gf, 1)},
                   {"gflops_bwd", io::rounded(gb, 1)},
                   {"gflops_fwdbwd", io::rounded(gfb, 1)},
                   {"ratio_to_sgemm", io::rounded(gfb / sgemm1.median, 3)},
                   {"gflops_fwdbwd_best", io::rounded(gfb_best, 1)},
                   {"ratio_to_sgemm_best", io::rounded(gfb_best / sgemm1.best, 3)},
                   {"effective", s.c_img >= 0}};
  if (s.extra) line["extra"] = true;
  out << line.dump() << std::endl;
}

}  // namespace

double sgemm_gflops_median(int n, int reps, int threads) {
  return (threads >= 2 ? sgemm2_gflops(n, reps) : sgemm_gflops(n, reps)).median;
}

void run_conv_bench(std::ostream& out, bool quick) {
  // The machine may be shared: record its load, and report best-of-N figures next to the
  // medians (contention only ever slows a run down).
  double load[3] = {-1.0, -1.0, -1.0};
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf %lf %lf", &load[0], &load[1], &load[2]) != 3) load[0] = -1.0;
    std::fclose(f);
  }
  const io::Json info = {{"figure", "info"},
                         {"hardware_threads", std::thread::hardware_concurrency()},
                         {"loadavg_1min", io::rounded(load[0], 2)},
                         {"quick", quick}};
  out << info.dump() << std::endl;
  const Rate s1 = sgemm_gflops(1024, quick ? 5 : 11);
  print_sgemm(out, 1024, 1, s1);
  print_sgemm(out, 2048, 1, sgemm_gflops(2048, quick ? 2 : 5));
  print_sgemm(out, 1024, 2, sgemm2_gflops(1024, quick ? 5 : 11));
  const int B = 16;
  // name, n, c_in, h, w, c_out, k, stride, pad, c_img, transpose, extra
  const Shape shapes[] = {
      {"6->64@64x64", B, 6, 64, 64, 64, 3, 1, 1, -1, false, false},
      {"64->64@32x32", B, 64, 32, 32, 64, 3, 1, 1, -1, false, false},
      {"128->128@16x16", B, 128, 16, 16, 128, 3, 1, 1, -1, false, false},
      {"131->24@64x64", B, 131, 64, 64, 24, 3, 1, 1, 3, false, false},
      {"24->24@64x64", B, 24, 64, 64, 24, 3, 1, 1, -1, false, false},
      {"24->12@64x64", B, 24, 64, 64, 12, 3, 1, 1, -1, false, false},
      {"8->4@64x64", B, 8, 64, 64, 4, 3, 1, 1, -1, false, false},
      // Extras (quick = false only).
      {"128->128@8x8", B, 128, 8, 8, 128, 3, 1, 1, -1, false, true},
      {"64->128@32x32", B, 64, 32, 32, 128, 3, 1, 1, -1, false, true},
      {"12->24@64x64", B, 12, 64, 64, 24, 3, 1, 1, -1, false, true},
      {"27->24@64x64", B, 27, 64, 64, 24, 3, 1, 1, -1, false, true},
      {"48->24@32x32", B, 48, 32, 32, 24, 3, 1, 1, -1, false, true},
      {"24->48@32x32", B, 24, 32, 32, 48, 3, 1, 1, -1, false, true},
      {"0+128->24@64x64", B, 128, 64, 64, 24, 3, 1, 1, 0, false, true},
      {"24->48@64x64", B, 24, 64, 64, 48, 2, 2, 0, -1, false, true},
      {"384->768@4x4", B, 384, 4, 4, 768, 2, 2, 0, -1, false, true},
      {"48->24@32x32", B, 48, 32, 32, 24, 0, 0, 0, -1, true, true},
      {"768->384@2x2", B, 768, 2, 2, 384, 0, 0, 0, -1, true, true},
  };
  for (const Shape& s : shapes) {
    if (quick && s.extra) continue;
    bench_shape(out, s, quick ? 5 : 11, s1);
  }
}

}  // namespace laof::bench
