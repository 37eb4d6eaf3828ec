#pragma once
// Run log: scalar metrics of a training run, written to
//   DIR/metrics.jsonl                  one JSON object per line: {"step":N,"name":value,...}
//                                      (values to 9 significant digits; non-finite ones null)
//   DIR/events.out.tfevents.<t>.laof   TensorBoard event file: TFRecord framing
//       [u64 length][u32 masked_crc32c(length)][Event bytes][u32 masked_crc32c(bytes)]
//       first record Event{file_version:"brain.Event:2"}, then one Event per log() call with
//       a Summary of simple_value scalars.
// Both files are appended and flushed after every call, so a killed run keeps what it logged.
#include <cstdint>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

namespace laof::io {

class RunLog {
 public:
  explicit RunLog(const std::string& dir);
  void log(int64_t step, const std::vector<std::pair<std::string, double>>& scalars);
  const std::string& events_path() const { return events_path_; }
  const std::string& jsonl_path() const { return jsonl_path_; }

 private:
  void write_record(const std::string& bytes);
  std::string events_path_, jsonl_path_;
  std::ofstream events_, jsonl_;
};

// Reads back the scalars of an event file (for tests and `laof results`); throws naming the
// file on bad framing or CRC.
std::vector<std::pair<int64_t, std::vector<std::pair<std::string, float>>>> read_events(
    const std::string& path);

}  // namespace laof::io
