// Frozen ONNX encoders (issue 18): the project's own patch encoder run through OpenCV's dnn
// module against the same encoder computed directly (the known answer), the dataset job that
// stores every frame's and flow image's features (complete, idempotent, independent of the
// thread count), and clear errors for a wrong encoder or wrong frames.
// GCC 12 at -O3 reports a null dereference inside make_trajectory's vector::resize that cannot
// happen (see tests/data/paper_layout_util.h); the warning is off for this file.
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "common/temp_dir.h"
#include "data/trajectory_file.h"
#include "data_test_util.h"
#include "features/extract.h"
#include "features/onnx_encoder.h"
#include "features/patch_encoder.h"
#include "io/files.h"
#include "nn/rng.h"
#include "nn/safetensors.h"

namespace laof::features {
namespace {
namespace fs = std::filesystem;

PatchEncoderSpec small_spec(int size = 16) {
  PatchEncoderSpec s;
  s.image_size = size;
  s.patch = 4;
  s.dim = 8;
  s.seed = 5;
  return s;
}

std::vector<uint8_t> random_frames(int n, int size, uint64_t seed) {
  nn::CounterRng rng(seed, {1});
  std::vector<uint8_t> f(static_cast<size_t>(n) * size * size * 3);
  for (auto& v : f) v = static_cast<uint8_t>(rng.next_u32());
  return f;
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i)
    m = std::max(m, std::fabs(static_cast<double>(a[i]) - b[i]));
  return m;
}

TEST(Features, PatchEncoderThroughOpenCvEqualsTheDirectComputation) {
  const test::TempDir tmp;
  const PatchEncoderSpec s = small_spec();
  const std::string path = tmp.file("enc.onnx");
  const PatchEncoderWeights w = write_patch_encoder_onnx(path, s);
  const EncoderGraphInfo info = read_encoder_info(path);
  EXPECT_EQ(info.input, "image");
  EXPECT_EQ(info.input_shape, (std::vector<int64_t>{-1, 3, 16, 16}));
  EXPECT_EQ(info.outputs, std::vector<std::string>{"patch_features"});
  const OnnxEncoder enc(path);
  EXPECT_EQ(enc.image_size(), 16);
  EXPECT_EQ(enc.tokens(), 16);
  EXPECT_EQ(enc.dim(), 8);
  const std::vector<uint8_t> frames = random_frames(5, 16, 3);
  const std::vector<float> got = enc.encode(frames.data(), 5, 16, 16, "frames");
  const std::vector<float> want = patch_encoder_reference(s, w, frames.data(), 5);
  EXPECT_LT(max_abs_diff(got, want), 1e-4);
  // A batch of one gives the same features as the batch of five (no cross-frame effect).
  const std::vector<float> one = enc.encode(frames.data() + 2 * 16 * 16 * 3, 1, 16, 16, "frame 2");
  for (size_t i = 0; i < one.size(); ++i) EXPECT_EQ(one[i], got[2 * 16 * 8 + i]);
  // The same spec writes the same bytes; another seed, other weights.
  write_patch_encoder_onnx(tmp.file("again.onnx"), s);
  EXPECT_EQ(io::read_file(path), io::read_file(tmp.file("again.onnx")));
  PatchEncoderSpec other = s;
  other.seed = 6;
  EXPECT_NE(patch_encoder_weights(other).w, w.w);
}

// Two dataset files (train and test), trajectories with frames and flow images.
void write_dataset(const std::string& dir, int size, uint64_t seed) {
  fs::create_directories(dir);
  std::vector<data::Trajectory> train, test;
  for (int k = 1; k <= 3; ++k)
    train.push_back(data::test::make_trajectory(k, 5 + k, size, size, false, true, seed));
  for (int k = 4; k <= 5; ++k)
    test.push_back(data::test::make_trajectory(k, 4, size, size, false, true, seed));
  data::write_trajectory_file(dir + "/train-00000.hdf5", {}, train);
  data::write_trajectory_file(dir + "/test-00000.hdf5", {}, test);
}

TEST(Features, ExtractStoresEveryFrameAndFlowImageAndIsIdempotent) {
  const test::TempDir tmp;
  const std::string dir = tmp.file("data");
  write_dataset(dir, 16, 7);
  const PatchEncoderSpec s = small_spec();
  const PatchEncoderWeights w = write_patch_encoder_onnx(tmp.file("enc.onnx"), s);
  ExtractOptions o;
  o.onnx = tmp.file("enc.onnx");
  o.threads = 2;
  o.batch = 3;  // groups of 6-8 frames cross batch boundaries
  const ExtractResult r = extract_features(dir, o);
  EXPECT_EQ(r.files, 2);
  EXPECT_EQ(r.written, 2);
  EXPECT_EQ(r.already_done, 0);
  EXPECT_EQ(r.frames, 2 * (6 + 7 + 8 + 4 + 4));  // frames and flow images
  const nn::SafetensorsFile f = nn::read_safetensors(features_path(dir, "train-00000.hdf5"));
  EXPECT_EQ(f.metadata.at("encoder_output"), "patch_features");
  EXPECT_EQ(f.metadata.at("tokens"), "16");
  for (int k = 1; k <= 3; ++k) {
    const data::Trajectory t = data::test::make_trajectory(k, 5 + k, 16, 16, false, true, 7);
    const std::string g = "demo" + std::to_string(k);
    const nn::NamedTensor& obs = f.at(g + "/obs");
    const nn::NamedTensor& sam = f.at(g + "/obs_sam");
    ASSERT_EQ(obs.shape, (std::vector<int64_t>{5 + k, 16, 8})) << g;
    ASSERT_EQ(sam.shape, obs.shape) << g;
    EXPECT_LT(
        max_abs_diff(nn::to_vector<float>(obs), patch_encoder_reference(s, w, t.obs.data(), t.T)),
        1e-4);
    EXPECT_LT(max_abs_diff(nn::to_vector<float>(sam),
                           patch_encoder_reference(s, w, t.obs_sam.data(), t.T)),
              1e-4);
  }
  // A rerun leaves both files alone; one thread writes the same bytes as two.
  const std::string before = io::read_file(features_path(dir, "test-00000.hdf5"));
  const ExtractResult again = extract_features(dir, o);
  EXPECT_EQ(again.written, 0);
  EXPECT_EQ(again.already_done, 2);
  fs::remove_all(dir + "/features");
  o.threads = 1;
  extract_features(dir, o);
  EXPECT_EQ(io::read_file(features_path(dir, "test-00000.hdf5")), before);
  // A rewritten dataset file is done again; the other is not.
  std::vector<data::Trajectory> test;
  for (int k = 4; k <= 5; ++k)
    test.push_back(data::test::make_trajectory(k, 4, 16, 16, false, true, 8));
  data::write_trajectory_file(dir + "/test-00000.hdf5", {}, test);
  const ExtractResult changed = extract_features(dir, o);
  EXPECT_EQ(changed.written, 1);
  EXPECT_EQ(changed.already_done, 1);
  EXPECT_NE(io::read_file(features_path(dir, "test-00000.hdf5")), before);
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(Features, BadEncodersAndFramesAreClearErrors) {
  const test::TempDir tmp;
  const std::string dir = tmp.file("data");
  write_dataset(dir, 16, 7);
  const std::string big = tmp.file("enc32.onnx");
  write_patch_encoder_onnx(big, small_spec(32));
  ExtractOptions o;
  o.onnx = big;
  const std::string size = error_of([&] { extract_features(dir, o); });
  EXPECT_NE(size.find(big + ": input 'image' takes 32x32 images"), std::string::npos) << size;
  EXPECT_NE(size.find("-00000.hdf5 demo"), std::string::npos) << size;
  EXPECT_NE(size.find("16x16 frames"), std::string::npos) << size;
  EXPECT_FALSE(fs::exists(dir + "/features/train-00000.safetensors"));
  const std::string missing = error_of([&] { OnnxEncoder e(big, "nosuch"); });
  EXPECT_NE(missing.find(big + ": no output 'nosuch' (outputs: patch_features)"), std::string::npos)
      << missing;
  const std::string junk = tmp.file("junk.onnx");
  std::ofstream(junk) << "not a model at all";
  const std::string bad = error_of([&] { OnnxEncoder e(junk); });
  EXPECT_NE(bad.find(junk + ": not an ONNX model"), std::string::npos) << bad;
  const std::string absent = error_of([&] { OnnxEncoder e(tmp.file("none.onnx")); });
  EXPECT_NE(absent.find("none.onnx"), std::string::npos) << absent;
  EXPECT_NE(error_of([] { parse_normalise("zscore"); }).find("laof, imagenet"), std::string::npos);
  EXPECT_NE(error_of([] {
              patch_encoder_weights(PatchEncoderSpec{30, 4, 8, 1});
            }).find("divide the image size 30"),
            std::string::npos);
}

}  // namespace
}  // namespace laof::features
