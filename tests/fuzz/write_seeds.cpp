// laof_fuzz_seeds [DIR]: writes the fuzzers' seeds -- valid inputs of each kind, so that the
// fuzzers start from what the readers accept -- as DIR/<target>/seed-* (default: the checked-in
// corpus, tests/fuzz/corpus). Run it after a format change and commit the result; the ctest
// fuzz.seeds_are_current fails while the checked-in seeds differ from what this writes.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "data/trajectory_file.h"
#include "nn/checkpoint.h"

namespace laof::fuzz {

nn::ParamStore& fuzz_store();  // targets/checkpoint.cpp

namespace {

namespace fs = std::filesystem;

std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write(const fs::path& p, const std::vector<uint8_t>& b) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary)
      .write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

void write_seeds(const fs::path& corpus) {
  const fs::path tmp = fs::temp_directory_path() / "laof-fuzz-seeds";
  fs::create_directories(tmp);
  // Job specs.
  const std::string tiny =
      "name: \"tiny\"\ntraining {\n  data { synthetic: \"rolling_noise\" }\n  model {\n"
      "    method: \"laof\"\n    image_size: 16\n    impala_channels: [4, 8, 8]\n"
      "    impala_features: 32\n    unet_base: 4\n  }\n  optim { lr: 0.002 warmup_steps: 5 }\n"
      "  steps: 20\n  batch_size: 16\n  micro_shards: 4\n  seed: 7\n  checkpoint_every: 5\n}\n";
  write(corpus / "job_spec" / "seed-tiny", {tiny.begin(), tiny.end()});
  std::string with_ov = tiny;
  with_ov.push_back('\0');
  with_ov += "steps=100\nmodel.impala_channels=2,4,4\nbatch_size=8";
  write(corpus / "job_spec" / "seed-overrides", {with_ov.begin(), with_ov.end()});
  const std::string ds =
      "name: \"d\"\ntraining { data { dataset_dir: \"/nonexistent\" flow_field: \"obs_of\" }\n"
      "  model { method: \"lapo\" latent: \"gaussian\" } steps: 5 distill { steps: 3 } }\n";
  write(corpus / "job_spec" / "seed-dataset", {ds.begin(), ds.end()});
  // A checkpoint of the fuzz store.
  {
    nn::TrainingState st;
    st.model = "fuzz";
    st.params = fuzz_store().init_params(1);
    st.buffers = fuzz_store().init_buffers(1);
    st.step = 3;
    const std::string p = (tmp / "ckpt.safetensors").string();
    nn::save_checkpoint(p, fuzz_store(), st);
    write(corpus / "checkpoint" / "seed-ckpt", read_bytes(p));
  }
  // Trajectory files: discrete with every optional field, and continuous.
  for (int variant = 0; variant < 2; ++variant) {
    data::Trajectory t;
    t.T = 3;
    t.H = t.W = 4;
    t.obs.assign(t.T * t.frame_bytes(), 7);
    if (variant == 0) {
      t.ta = {0, 1, 2};
      t.gt_mask.assign(static_cast<size_t>(t.T * t.H * t.W), 1);
      t.gt_flow.assign(static_cast<size_t>(t.T * t.H * t.W * 2), 0.5f);
      t.obs_of.assign(t.T * t.frame_bytes(), 3);
      t.obs_sam.assign(t.T * t.frame_bytes(), 4);
      t.mask_nums = {1, 1, 0};
      t.instruction = "go";
    } else {
      t.action_dim = 2;
      t.actions = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f};
    }
    t.done = {0, 0, 1};
    t.rewards = {0.f, 1.f, 0.f};
    t.ep_returns = {1.f, 1.f, 1.f};
    const std::string p = (tmp / "traj.h5").string();
    data::WriteOptions o;
    o.gzip_level = variant == 0 ? 4 : 0;
    data::TrajectoryFileWriter w(p, o);
    w.add(t);
    w.commit({{"env", "fish"}});
    write(corpus / "trajectory_raw" / ("seed-" + std::to_string(variant)), read_bytes(p));
  }
  // Structured trajectory files: byte strings that choose small valid-looking groups.
  for (int k = 0; k < 4; ++k) {
    std::vector<uint8_t> b(512);
    for (size_t i = 0; i < b.size(); ++i) b[i] = static_cast<uint8_t>((i * 37 + k * 11) % 200);
    write(corpus / "trajectory" / ("seed-" + std::to_string(k)), b);
  }
  // Wire samples: a few byte strings that walk through the sample kinds.
  for (int k = 0; k < 7; ++k) {
    std::vector<uint8_t> b = {3,
                              'w',
                              '-',
                              '1',
                              3,
                              'j',
                              '.',
                              '1',
                              4,
                              's',
                              'p',
                              'e',
                              'c',
                              2,
                              'o',
                              'k',
                              static_cast<uint8_t>(k)};
    b.resize(b.size() + 64, static_cast<uint8_t>(k + 1));
    write(corpus / "wire" / ("seed-" + std::to_string(k)), b);
  }
  fs::remove_all(tmp);
}

}  // namespace
}  // namespace laof::fuzz

int main(int argc, char** argv) {
  try {
    const std::filesystem::path dir = argc > 1 ? argv[1] : LAOF_FUZZ_CORPUS;
    laof::fuzz::write_seeds(dir);
    std::printf("seeds written under %s\n", dir.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "laof_fuzz_seeds: %s\n", e.what());
    return 1;
  }
}
