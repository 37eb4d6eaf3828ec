#include "coordinator/journal.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "io/atomic_file.h"
#include "io/files.h"

namespace laof::service {
namespace {

TEST(Journal, ReplayFollowsRecordsInOrder) {
  const JournalState st = replay_journal(
      "submitted 3 1700000000000 req-1\n"
      "state queued\n"
      "state running\n"
      "task train_shard 0 w1\n"
      "task train_shard 1 w2\n"
      "checkpoint 5 ckpt-5.safetensors\n"
      "checkpoint 10 ckpt-10.safetensors\n"
      "step 11 0.5\n"
      "rollback 10\n"  // (a lost range owner: progress only, the checkpoint stays)
      "policy_checkpoint 4 policy-4.safetensors\n"
      "state failed worker w1: out of memory\n");
  EXPECT_EQ(st.seq, 3);
  EXPECT_EQ(st.request_id, "req-1");
  EXPECT_EQ(st.state, JobState::kFailed);
  EXPECT_EQ(st.message, "worker w1: out of memory");
  EXPECT_EQ(st.tasks_done.size(), 2u);
  EXPECT_TRUE(st.tasks_done.count({TaskKind::kTrainShard, 1}));
  EXPECT_EQ(st.checkpoint_step, 10);
  EXPECT_EQ(st.checkpoint_file, "ckpt-10.safetensors");
  EXPECT_EQ(st.policy_checkpoint_step, 4);  // stage 2's own: stage 1's stays
  EXPECT_EQ(st.policy_checkpoint_file, "policy-4.safetensors");
  EXPECT_FALSE(st.has_result);
  EXPECT_TRUE(st.skipped.empty());
}

TEST(Journal, TornAndUnknownRecordsAreSkipped) {
  const JournalState st = replay_journal(
      "submitted 1 5 r\nstate running\ncheckpoint 5 ckpt-5.safetensors\nbogus record\n"
      "checkpoint x y\nresult 20 0.5 " +
      std::string(64, 'a') + " final.safetensors\ncheckpoint 10 ckpt-1");
  EXPECT_EQ(st.state, JobState::kRunning);
  EXPECT_EQ(st.checkpoint_step, 5);  // the torn "checkpoint 10" is not trusted
  EXPECT_TRUE(st.has_result);
  EXPECT_EQ(st.result_steps, 20);
  EXPECT_FLOAT_EQ(st.result_loss, 0.5f);
  ASSERT_EQ(st.skipped.size(), 3u);
  EXPECT_EQ(st.skipped[0], "bogus record");
  EXPECT_EQ(st.skipped[2], "checkpoint 10 ckpt-1");
}

TEST(Journal, AppendsSurviveReopenAndAtomicWritesReplace) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("laof-journal-" + std::to_string(getpid())))
          .string();
  io::make_dirs(dir);
  {
    Journal j(dir + "/journal.log");
    j.append("submitted 1 2 r");
    j.append("state running");
  }
  {
    Journal j(dir + "/journal.log");
    j.append("checkpoint 4 ckpt-4.safetensors");
  }
  const JournalState st = replay_journal_file(dir + "/journal.log");
  EXPECT_EQ(st.state, JobState::kRunning);
  EXPECT_EQ(st.checkpoint_step, 4);
  io::write_file_atomic(dir + "/x.txt", "one");
  io::write_file_atomic(dir + "/x.txt", "two");
  EXPECT_EQ(io::read_file(dir + "/x.txt"), "two");
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.txt.tmp"));
  std::filesystem::remove_all(dir);
}

// Issue 14, defect 2: a record may hold any bytes (a newline in a submitted dataset_dir, a
// cancelling client's name, an OpenCV error text ending in one); the journal encodes it so that
// replay gives back exactly what was appended, and the file stays one record per line.
TEST(Journal, RecordsWithNewlinesControlCharactersAndAnyBytesRoundTrip) {
  std::string every_byte;
  for (int b = 0; b < 256; ++b) every_byte += static_cast<char>(b);
  const std::vector<std::string> messages = {
      "cannot start: cannot open '/data/a\nb/manifest.json'",
      "task failed on worker w1: OpenCV(4.6.0) error: (-215) ok in function 'imread'\n",
      "cancelled by 'evil\nstate done'",
      "\r\n\t\x01\x1b[31m\x7f \\ \\n \\\\n \\x0a \\",
      "\\leading backslash",
      every_byte,
      every_byte + every_byte + "\n",
      std::string(100000, '\n'),
  };
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("laof-journal-bytes-" + std::to_string(getpid())))
          .string();
  io::make_dirs(dir);
  for (const std::string& m : messages) {
    std::filesystem::remove(dir + "/journal.log");
    {
      Journal j(dir + "/journal.log");
      j.append("submitted 1 2 r");
      j.append("state failed " + m);
      j.append("checkpoint 4 ckpt-4.safetensors");
    }
    const std::string text = io::read_file(dir + "/journal.log");
    size_t lines = 0;
    for (char ch : text) lines += ch == '\n';
    EXPECT_EQ(lines, 3u) << "one line per record";
    const JournalState st = replay_journal(text);
    EXPECT_TRUE(st.skipped.empty()) << st.skipped.size();
    EXPECT_EQ(st.state, JobState::kFailed);
    EXPECT_EQ(st.message, m);
    EXPECT_EQ(st.checkpoint_step, 4);
    EXPECT_EQ(st.seq, 1);
  }
  std::filesystem::remove_all(dir);
}

// Journals written before records were encoded replay exactly as they did: a raw record is
// taken as it is, backslashes included.
TEST(Journal, JournalsWrittenBeforeEncodingReplayUnchanged) {
  const JournalState st = replay_journal(
      "submitted 2 5 req-7\nstate running\ntask train_shard 3 w\\1\n"
      "state failed cannot read 'C:\\new\\x41' (\\n is not a newline here)\n");
  EXPECT_TRUE(st.skipped.empty());
  EXPECT_EQ(st.seq, 2);
  EXPECT_TRUE(st.tasks_done.count({TaskKind::kTrainShard, 3}));
  EXPECT_EQ(st.message, "cannot read 'C:\\new\\x41' (\\n is not a newline here)");
}

// The per-step records the coordinator writes ("step <steps done> <loss>", progress only:
// the resume point is the checkpoint) are known records, not reported as skipped on every
// restart as if the journal were damaged.
TEST(Journal, StepRecordsAreKnownRecords) {
  const JournalState st = replay_journal(
      "submitted 1 5 r\nstate running\nstep 1 0.25\nstep 2 nan\ncheckpoint 2 ckpt-2.safetensors\n"
      "step x 1\n");
  EXPECT_EQ(st.checkpoint_step, 2);
  ASSERT_EQ(st.skipped.size(), 1u);
  EXPECT_EQ(st.skipped[0], "step x 1");
}

// The job's owner (the submitting client) is a record of its own; a journal written before
// owners were recorded replays with the owner unknown ("": anyone may cancel the job).
TEST(Journal, OwnerIsRecordedAndOldJournalsHaveNone) {
  const JournalState st = replay_journal("submitted 1 5 r\nowner alice@host one\nstate queued\n");
  EXPECT_TRUE(st.skipped.empty());
  EXPECT_EQ(st.owner, "alice@host one");
  const JournalState old = replay_journal("submitted 1 5 r\nstate queued\nstate running\n");
  EXPECT_TRUE(old.skipped.empty());
  EXPECT_EQ(old.owner, "");
  EXPECT_EQ(old.state, JobState::kRunning);
  ASSERT_EQ(replay_journal("owner\n").skipped.size(), 1u);  // an owner record names one
}

}  // namespace
}  // namespace laof::service
