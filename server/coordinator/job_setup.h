#pragma once
// What the coordinator decides about a job spec before and when it runs it: the job's id
// prefix, its kind, whether it may be accepted, whether two jobs may run side by side, and
// the driver that runs it (job_driver.h).
#include <memory>
#include <string>
#include <vector>

#include "coordinator/job_driver.h"
#include "coordinator/journal.h"
#include "laof/job.pb.h"

namespace laof::service {

// The spec's name reduced to [A-Za-z0-9_-], at most 40 characters ("job" when none is left).
std::string sanitize_name(const std::string& name);
JobKind job_kind(const proto::JobSpec& spec);
// Everything a job needs before it is accepted; throws std::invalid_argument with the reason.
void check_spec(const proto::JobSpec& spec);
// The coordinator's --out-root allow-list: with roots given (none: any output directory is
// accepted, as before), every directory the job writes (training.out_dir when set,
// dataset.out_dir, flow.dataset_dir, evaluation.out_dir) must be an absolute path that,
// lexically normalised (so "a/../.." cannot escape), lies at or below one of the roots; and,
// as far as it exists at submission, the same must hold with symlinks resolved (a symlink
// inside a root that points outside it is refused). A symlink created after submission is
// not caught: the roots should be directories that submitters cannot write links into.
// Throws std::invalid_argument naming the field, the path and the roots.
void check_out_roots(const proto::JobSpec& spec, const std::vector<std::string>& roots);
// The two jobs use a directory that one of them writes (the same one, or one inside the
// other): they may not run side by side.
bool conflict(const proto::JobSpec& x, const proto::JobSpec& y);
// The driver of the job's kind; throws std::invalid_argument / std::runtime_error when the
// job cannot start.
std::unique_ptr<JobDriver> make_driver(const proto::JobSpec& spec, const std::string& text,
                                       const std::string& id, const std::string& dir,
                                       const JournalState& j, Journal& journal);

}  // namespace laof::service
