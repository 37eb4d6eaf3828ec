// Recovery at start: every job of the state directory (server/coordinator/journal.h) is read
// back from its spec and journal replay; unfinished ones are queued again in submission order
// and resume from their last checkpoint (or their recorded tasks), finished ones publish
// their status and result again.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>

#include "coordinator/coordinator.h"
#include "io/files.h"
#include "jobs/job_spec.h"

namespace laof::service {

void Coordinator::recover() {
  namespace fs = std::filesystem;
  std::vector<std::pair<int64_t, std::string>> found;
  for (const auto& e : fs::directory_iterator(opt_.state_dir + "/jobs")) {
    if (!e.is_directory()) continue;
    const std::string id = e.path().filename().string();
    const std::string dir = e.path().string();
    try {
      JournalState js = replay_journal_file(dir + "/journal.log");
      for (const auto& line : js.skipped)
        spdlog::warn("job {}: journal record skipped: '{}'", id, line.substr(0, 80));
      const std::string text = io::read_file(dir + "/spec.textproto");
      // A job that was running is queued again (it resumes from its last checkpoint).
      auto job = new_job(id, dir, jobs::parse_spec(text), text, js.request_id,
                         js.state == JobState::kRunning ? JobState::kQueued : js.state);
      job->journal_state = js;
      job->status.owner = js.owner;
      job->status.message = js.message;
      job->status.step = js.has_result ? js.result_steps : js.checkpoint_step;
      if (js.has_result) {
        job->has_result = true;
        job->result.job_id = id;
        job->result.state = JobState::kDone;
        job->result.steps = js.result_steps;
        job->result.final_loss = js.result_loss;
        job->result.params_sha256 = js.result_sha;
        job->result.checkpoint = js.result_file != "-"  ? dir + "/" + js.result_file
                                 : job->spec.has_flow() ? job->spec.flow().dataset_dir()
                                                        : job->spec.dataset().out_dir();
        if (job->spec.has_training() && job->spec.training().distill().steps() > 0 &&
            !job->spec.training().out_dir().empty())  // a pipeline's, in its shared out_dir
          job->result.checkpoint = job->spec.training().out_dir() + "/" + js.result_file;
        try {
          job->result.details_json = io::read_file(dir + "/result.json");
        } catch (const std::exception&) {
        }
        job->status.loss = js.result_loss;
      }
      next_seq_ = std::max(next_seq_, js.seq + 1);
      if (!js.request_id.empty()) requests_[js.request_id] = id;
      found.emplace_back(js.seq, id);
      jobs_[id] = std::move(job);
    } catch (const std::exception& ex) {
      spdlog::error("state dir: job {} cannot be recovered: {}", id, ex.what());
    }
  }
  std::sort(found.begin(), found.end());
  for (const auto& [seq, id] : found) {
    Job& job = *jobs_[id];
    if (!terminal(job.status.state)) {
      queue_.push_back(id);
      spdlog::info("job {}: resuming ({}; last checkpoint at step {})", id,
                   to_string(job.journal_state.state), job.journal_state.checkpoint_step);
    }
    publish(job);
    if (job.has_result) write_msg(result_writer_, job.result);
  }
}

}  // namespace laof::service
