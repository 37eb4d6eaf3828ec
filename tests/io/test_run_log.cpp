// CRC-32C against published check values; run logs read back exactly.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "io/crc32c.h"
#include "io/run_log.h"

namespace laof::io {
namespace {

TEST(RunLog, Crc32cKnownAnswers) {
  EXPECT_EQ(crc32c("123456789", 9), 0xE3069283u);  // the standard check value
  const std::string zeros(32, '\0');
  EXPECT_EQ(crc32c(zeros.data(), zeros.size()), 0x8A9136AAu);  // RFC 3720 B.4
  const std::string ones(32, '\xff');
  EXPECT_EQ(crc32c(ones.data(), ones.size()), 0x62A8AB43u);
}

TEST(RunLog, EventsAndJsonlRoundTrip) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("laof_runlog_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::string events;
  {
    RunLog log(dir.string());
    log.log(0, {{"wm_loss", 0.5}, {"vq_perp", 3.25}});
    log.log(10, {{"wm_loss", 0.25}});
    events = log.events_path();
  }
  const auto back = read_events(events);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].first, 0);
  EXPECT_EQ(back[0].second[0].first, "wm_loss");
  EXPECT_EQ(back[0].second[0].second, 0.5f);
  EXPECT_EQ(back[0].second[1].second, 3.25f);
  EXPECT_EQ(back[1].first, 10);
  std::ifstream j(dir / "metrics.jsonl");
  std::string l1, l2;
  std::getline(j, l1);
  std::getline(j, l2);
  EXPECT_EQ(l1, "{\"step\":0,\"wm_loss\":0.5,\"vq_perp\":3.25}");
  EXPECT_EQ(l2, "{\"step\":10,\"wm_loss\":0.25}");
  // A flipped byte is caught by the CRC and reported with the file name.
  {
    std::fstream f(events, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-6, std::ios::end);
    f.put('\x7f');
  }
  try {
    read_events(events);
    ADD_FAILURE() << "corrupted event file was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(events), std::string::npos);
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace laof::io
