#pragma once
// The coordinator's state directory:
//   DIR/jobs/<job>/spec.textproto      the job spec as accepted (written atomically)
//   DIR/jobs/<job>/journal.log         append-only records, one per line, fsync'd
//   DIR/jobs/<job>/ckpt-<step>.safetensors, final.safetensors   (nn::save_checkpoint)
//   DIR/jobs/<job>/result.json         the final result (written atomically)
// Journal records (space separated, the last field may contain spaces):
//   submitted <seq> <unix_ms> <request_id>
//   owner <client id>                    the submitting client (journals written before this
//                                         record have none: owner unknown, see coordinator.h)
//   state <queued|running|done|failed|cancelled> [message]   (JobState texts, wire_enums.h)
//   task <kind> <index> <worker>          a task's result is in (and, for outputs, on disk);
//                                         kind: a TaskKind's text (wire_enums.h)
//   step <steps done> <loss>              a step (stage 1 or 2) is complete (progress only)
//   checkpoint <step> <file>              a checkpoint holding <step> completed steps
//   rollback <step>                       a sharded reduction lost a range owner and went
//                                         back to <step> (its last checkpoint, or 0); the
//                                         steps after it are done again (progress only)
//   policy_checkpoint <step> <file>       likewise for stage 2 (the latent policy's steps)
//   result <steps> <final_loss> <sha256> <file>   (flow / dataset jobs: "-" for both; steps =
//                                         tasks; the outputs are in the dataset directory)
// Replay reads the records in order; a torn last line (no newline) and unknown records are
// skipped (and reported), so a kill -9 during an append loses at most that record.
// Any bytes may appear in a record (a message can quote a submitted path or a worker's error
// text: newlines, control characters). A record without control characters (bytes < 0x20 and
// 0x7f) that does not start with a backslash is written as it is (so journals of earlier
// versions, which are all such records, replay unchanged); any other record is written as a
// backslash followed by the record with '\\' '\n' '\r' '\t' and '\xHH' escapes. No
// record keyword starts with a backslash, so the two forms cannot be confused.
#include <cstdint>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "transport/wire_enums.h"

namespace laof::service {

struct JournalState {
  int64_t seq = -1;
  int64_t submitted_ms = 0;
  std::string request_id;
  std::string owner;                   // "" when the journal has no owner record
  JobState state = JobState::kQueued;  // never kRejected (a rejected job has no journal)
  std::string message;
  std::set<std::pair<TaskKind, int64_t>> tasks_done;
  int64_t checkpoint_step = 0;  // 0: none
  std::string checkpoint_file;
  int64_t policy_checkpoint_step = 0;  // 0: none
  std::string policy_checkpoint_file;
  bool has_result = false;
  int64_t result_steps = 0;
  float result_loss = 0.f;
  std::string result_sha, result_file;
  std::vector<std::string> skipped;  // lines that were not understood
};

// One record as one line (without the newline), and back; decode returns false for a malformed
// escape.
std::string encode_journal_record(const std::string& record);
bool decode_journal_record(const std::string& line, std::string& record);

JournalState replay_journal(const std::string& text);
JournalState replay_journal_file(const std::string& path);

// Appends records to a journal file; each append is one write() followed by fdatasync().
class Journal {
 public:
  Journal() = default;
  explicit Journal(const std::string& path);
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;
  Journal(Journal&& o) noexcept;
  Journal& operator=(Journal&& o) noexcept;
  ~Journal();
  void append(const std::string& record);  // any bytes (encode_journal_record)

 private:
  int fd_ = -1;
  std::string path_;
};

}  // namespace laof::service
