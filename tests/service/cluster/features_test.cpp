// Features jobs over the service (issue 18): one task per dataset file on the workers writes
// the bytes `laof features extract` writes in one process; a rerun finds every file up to date
// and encodes nothing; an encoder that does not load is refused at submission.
#include <filesystem>
#include <map>

#include "cluster.h"
#include "envs/generate.h"
#include "features/extract.h"
#include "features/patch_encoder.h"
#include "io/files.h"
#include "jobs/job_spec.h"
#include "jobs/task_specs.h"

namespace laof::service::testing {
namespace {

namespace fs = std::filesystem;

// Every features file of the dataset, by name, with its bytes.
std::map<std::string, std::string> features_bytes(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir + "/features"))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = io::read_file(e.path());
  return out;
}

TEST(ClusterFeatures, PerFileTasksWriteWhatLaofFeaturesExtractWrites) {
  Cluster c;
  const std::string data = c.dir() + "/fish16", onnx = c.dir() + "/enc.onnx";
  envs::GenerateOptions g = jobs::generate_options(
      jobs::parse_spec(io::read_file(jobs_file("fish16-dataset.textproto"))).dataset());
  g.out_dir = data;
  envs::generate_dataset(g);
  features::PatchEncoderSpec s;
  s.image_size = 16;
  s.patch = 4;
  s.dim = 8;
  features::write_patch_encoder_onnx(onnx, s);
  const size_t files = features::extract_files(data).size();
  ASSERT_GE(files, 2u);
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  const std::vector<std::string> ov = {"dataset_dir=" + data, "onnx=" + onnx};
  const std::string job = c.submit("fish16-features.textproto", ov);
  const JobStatusMsg st = c.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(st.step, static_cast<int64_t>(files));
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_EQ(json_field(r.out, "features"), std::to_string(files)) << r.out;
  EXPECT_NE(r.out.find("\"workers\":[\"w1\",\"w2\"]"), std::string::npos) << r.out;
  const std::map<std::string, std::string> svc = features_bytes(data);
  ASSERT_EQ(svc.size(), files);
  // The same files from `laof features extract` in this process (the same dataset files, so
  // the same source stamps).
  fs::remove_all(data + "/features");
  features::ExtractOptions o = jobs::features_options(
      jobs::parse_spec("features { dataset_dir: \"" + data + "\" onnx: \"" + onnx + "\" batch: 5 }")
          .features());
  o.threads = 2;
  const features::ExtractResult local = features::extract_features(data, o);
  EXPECT_EQ(local.written, static_cast<int>(files));
  EXPECT_TRUE(features_bytes(data) == svc) << "the service's features differ from extract's";
  // Each frame and flow image was encoded once, on one worker.
  EXPECT_EQ(std::stod("0" + json_field(r.out, "frames")), static_cast<double>(local.frames))
      << r.out;
  // A rerun: every file is up to date, nothing is encoded.
  const std::string again = c.submit("fish16-features.textproto", ov);
  ASSERT_EQ(c.wait_done(again).state, JobState::kDone);
  EXPECT_EQ(json_field(c.cli({"results", again, "--json"}).out, "frames"), "0");
  EXPECT_TRUE(features_bytes(data) == svc);
  // An encoder that is not there is refused at submission, naming the field and the file.
  const CliResult bad = c.cli({"submit", jobs_file("fish16-features.textproto"),
                               "dataset_dir=" + data, "onnx=" + c.dir() + "/missing.onnx"});
  EXPECT_EQ(bad.rc, 1) << bad.out;
  EXPECT_NE(bad.out.find("features.onnx"), std::string::npos) << bad.out;
  EXPECT_NE(bad.out.find("missing.onnx"), std::string::npos) << bad.out;
}

}  // namespace
}  // namespace laof::service::testing
