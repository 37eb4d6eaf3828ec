#include "worker.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdlib>
#include <exception>
#include <functional>

#include "flow/job.h"
#include "flow/opencv_threads.h"
#include "flow/part.h"
#include "jobs/numerics_fingerprint.h"
#include "jobs/run.h"
#include "jobs/task_specs.h"
#include "nn/optim/ranges.h"
#include "nn/parallel.h"
#include "transport/origin.h"
#include "transport/task_ids.h"

namespace laof::service {
namespace {
using Clock = std::chrono::steady_clock;
int64_t ns_of(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}
int64_t steady_ns() {
  return ns_of(Clock::now());
}
int64_t steady_ms() {
  return steady_ns() / 1000000;
}
std::string hostname() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "?";
  return buf;
}
}  // namespace

TestFault test_fault_from_env() {
  const char* v = std::getenv("LAOF_TEST_FAULT");
  if (!v || !*v) return TestFault::kNone;
  const std::string s = v;
  if (s == "fail") return TestFault::kFail;
  if (s == "hang") return TestFault::kHang;
  if (s == "no_params") return TestFault::kNoParams;
  throw std::invalid_argument("LAOF_TEST_FAULT='" + s + "': expected fail, hang or no_params");
}

Worker::Worker(const ServiceArgs& args, WorkerOptions opt)
    : args_(args),
      opt_(std::move(opt)),
      participant_(args.dds),
      topics_(participant_),
      // Status, log lines and results only in partitions of the worker's own (transport/origin.h).
      pub_(make_publisher(participant_,
                          args.public_status
                              ? std::vector<std::string>{from_partition(args.ns, opt_.id), ""}
                              : std::vector<std::string>{from_partition(args.ns, opt_.id)})),
      coord_pub_(make_publisher(participant_, coord_partition(args.ns, opt_.id))),
      own_sub_(make_subscriber(participant_, worker_partition(args.ns, opt_.id))),
      status_writer_(make_writer(pub_.get(), topics_.worker_status, Profile::kState)),
      result_writer_(make_writer(coord_pub_.get(), topics_.shard_result, Profile::kBulk)),
      log_writer_(make_writer(pub_.get(), topics_.log, Profile::kLog)),
      assign_reader_(make_reader(own_sub_.get(), topics_.assign, Profile::kCommand)),
      params_reader_(make_reader(own_sub_.get(), topics_.params, Profile::kBulk)),
      peer_pub_(make_publisher(participant_, peer_partition(args.ns, opt_.id))),
      peer_sub_(make_subscriber(participant_, peer_partition(args.ns, "*"))),
      param_range_writer_(make_writer(peer_pub_.get(), topics_.param_range, Profile::kState)),
      param_range_reader_(make_reader(peer_sub_.get(), topics_.param_range, Profile::kState)),
      grad_reader_(make_reader(own_sub_.get(), topics_.grad_range, Profile::kBulk)),
      owner_(make_owner()),
      ws_(participant_),
      shards_meter_(steady_ms()),
      in_meter_(steady_ms()),
      out_meter_(steady_ms()) {
  fault_ = test_fault_from_env();
  if (fault_ != TestFault::kNone)
    spdlog::warn("worker {}: test fault injection LAOF_TEST_FAULT={} is active", opt_.id,
                 std::getenv("LAOF_TEST_FAULT"));
  ws_.attach_reader(assign_reader_.get());
  ws_.attach_reader(params_reader_.get());
  ws_.attach_reader(param_range_reader_.get());
  ws_.attach_reader(grad_reader_.get());
  if (jobs::fingerprint_salt_from_env() != 0)
    spdlog::warn(
        "worker {}: test hook LAOF_TEST_FINGERPRINT_SALT={} is active (its numerics "
        "fingerprint stands for another CPU's)",
        opt_.id, std::getenv("LAOF_TEST_FINGERPRINT_SALT"));
  const auto t0 = Clock::now();
  status_.numerics_fingerprint = jobs::numerics_fingerprint();
  spdlog::info("worker {}: numerics fingerprint {} ({:.0f} ms)", opt_.id,
               status_.numerics_fingerprint,
               std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  status_.worker_id = opt_.id;
  status_.host = hostname();
  status_.pid = static_cast<int32_t>(getpid());
  status_.threads = opt_.threads;
  status_.state = WorkerState::kIdle;
  heartbeat_ = std::thread([this] { heartbeat_loop(); });
}

Worker::~Worker() {
  stop_heartbeat_ = true;
  heartbeat_.join();
  try {
    set_state(WorkerState::kStopping, "");
    dispose_worker(status_writer_, opt_.id);
  } catch (const std::exception&) {
  }
}

void Worker::count_shard(double compute_ms, uint64_t bytes_sent) {
  std::lock_guard<std::mutex> lock(status_mu_);
  const int64_t t = steady_ms();
  shards_meter_.add(t, 1.0, compute_ms);
  out_meter_.add(t, static_cast<double>(bytes_sent));
}

void Worker::count_bytes_in(uint64_t bytes) {
  std::lock_guard<std::mutex> lock(status_mu_);
  in_meter_.add(steady_ms(), static_cast<double>(bytes));
}

void Worker::count_bytes_out(uint64_t bytes) {
  std::lock_guard<std::mutex> lock(status_mu_);
  out_meter_.add(steady_ms(), static_cast<double>(bytes));
}

void Worker::refresh_throughput() {
  const int64_t t = steady_ms();
  status_.shards_per_s = shards_meter_.per_second(t);
  status_.mean_shard_ms = shards_meter_.mean_duration(t);
  status_.bytes_in = static_cast<uint64_t>(in_meter_.total());
  status_.bytes_out = static_cast<uint64_t>(out_meter_.total());
  status_.bytes_in_per_s = in_meter_.per_second(t);
  status_.bytes_out_per_s = out_meter_.per_second(t);
}

void Worker::heartbeat_loop() {
  while (!stop_heartbeat_) {
    try {
      std::lock_guard<std::mutex> lock(status_mu_);
      refresh_throughput();
      status_.updated_ms = now_ms();
      write_msg(status_writer_, status_);
    } catch (const std::exception& e) {
      spdlog::warn("heartbeat: {}", e.what());
    }
    for (int i = 0; i < 10 && !stop_heartbeat_; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

void Worker::set_state(WorkerState state, const std::string& job) {
  std::lock_guard<std::mutex> lock(status_mu_);
  status_.state = state;
  status_.job_id = job;
  refresh_throughput();
  status_.updated_ms = now_ms();
  write_msg(status_writer_, status_);
}

void Worker::log(const std::string& job, int level, const std::string& text) {
  spdlog::log(static_cast<spdlog::level::level_enum>(level), "job {}: {}", job, text);
  try {
    write_msg(log_writer_, LogMsg{job, opt_.id, now_ms(), level, text});
  } catch (const std::exception&) {
  }
}

void Worker::on_params(const ChunkView& c) {
  if (fault_ == TestFault::kNoParams) return;
  if (auto e = check_id(c.job_id, "job id"); !e.empty() || c.worker_id != opt_.id) return;
  if (c.total_floats == 0 || c.total_floats > kMaxTensorFloats) return;
  if (auto e = validate(c, c.total_floats); !e.empty()) {
    spdlog::warn("parameter chunk dropped: {}", e);
    return;
  }
  // Drop older steps of the same job: only the newest parameters are ever needed.
  for (auto it = incoming_.begin(); it != incoming_.end();) {
    if (std::get<0>(it->first) == c.job_id && std::get<1>(it->first) < c.step)
      it = incoming_.erase(it);
    else
      ++it;
  }
  const auto key = std::make_tuple(c.job_id, c.step, c.attempt);
  auto it = incoming_.find(key);
  if (it == incoming_.end()) {
    if (incoming_.size() >= 8) incoming_.erase(incoming_.begin());
    it = incoming_.emplace(key, Incoming{TensorAssembly(c.total_floats), Clock::now(), 0, backlog_})
             .first;
  }
  if (it->second.tensor.total() != c.total_floats) return;
  it->second.tensor.add(c);
  count_bytes_in(c.n * sizeof(float));
  if (it->second.tensor.complete() && it->second.complete_ns == 0)
    it->second.complete_ns = steady_ns();
}

void Worker::run(const sys::StopSignals& stop) {
  spdlog::info("worker {} up: {} threads, domain {}, partition '{}'", opt_.id, opt_.threads,
               participant_.domain(), args_.ns);
  while (!stop.stopping()) {
    const auto wait_start = Clock::now();
    ws_.wait(std::chrono::milliseconds(200));
    // When the wait returned at once after an assignment ran, what is taken now may have
    // arrived at any time while it ran: its arrival time is unknown.
    backlog_ = ran_since_wait_ && Clock::now() - wait_start < std::chrono::milliseconds(1);
    ran_since_wait_ = false;
    if (stop.stopping()) break;
    // The range owner's inputs: whatever one of them throws is logged and dropped.
    const auto owning = [&](const char* what, const std::function<void()>& f) {
      try {
        f();
      } catch (const DdsError&) {
        throw;
      } catch (const std::exception& e) {
        spdlog::warn("{} dropped: {}", what, e.what());
      }
    };
    try {
      // Assignments first: a range's own_ranges comes before its state in most cases (the
      // owner keeps a state that comes first until then).
      drain<laof_wire_Assign>(
          assign_reader_.get(), [&](const laof_wire_Assign& s, const dds_sample_info_t& i) {
            if (!i.valid_data) return;
            AssignMsg a = from_wire(s);
            if (auto e = validate(a); !e.empty() || a.worker_id != opt_.id) {
              spdlog::warn("assignment dropped: {}", e.empty() ? "not for this worker" : e);
              return;
            }
            if (range_command(a.kind)) {
              owning("range command", [&] { owner_.on_command(a); });
              return;
            }
            pending_.push_back({std::move(a), Clock::now(), backlog_});
          });
      drain<laof_wire_TensorChunk>(params_reader_.get(),
                                   [&](const laof_wire_TensorChunk& s, const dds_sample_info_t& i) {
                                     if (!i.valid_data) return;
                                     const ChunkView c = from_wire(s);
                                     if (c.range < 0) return on_params(c);
                                     count_bytes_in(c.n * sizeof(float));
                                     owning("range state chunk", [&] { owner_.on_state(c); });
                                   });
      drain<laof_wire_TensorChunk>(grad_reader_.get(),
                                   [&](const laof_wire_TensorChunk& s, const dds_sample_info_t& i) {
                                     if (!i.valid_data) return;
                                     const ChunkView c = from_wire(s);
                                     if (c.worker_id != opt_.id)
                                       count_bytes_in(c.n * sizeof(float));
                                     owning("gradient slice", [&] { owner_.on_slice(c); });
                                   });
      drain<laof_wire_RangeChunk>(param_range_reader_.get(), [&](const laof_wire_RangeChunk& s,
                                                                 const dds_sample_info_t& i) {
        if (i.valid_data) return on_param_range(from_wire(s));
        // A range given up by its owner (the job is over, or the epoch replaced).
        if (i.instance_state == DDS_IST_ALIVE) return;
        auto it = peer_params_.find({str(s.job_id), static_cast<int>(s.range)});
        if (it != peer_params_.end() && it->second.epoch == s.attempt) peer_params_.erase(it);
      });
    } catch (const DdsError& e) {
      spdlog::error("DDS error: {}", e.what());
      continue;
    }
    // Run the oldest assignment whose parameters are complete; drop superseded ones.
    while (!pending_.empty()) {
      Pending& p = pending_.front();
      bool superseded = false;
      for (const Pending& q : pending_)
        if (q.assign.job_id == p.assign.job_id && q.assign.step > p.assign.step) superseded = true;
      auto it = incoming_.find(std::make_tuple(p.assign.job_id, p.assign.step, p.assign.attempt));
      const bool ranged = !p.assign.owners.empty();
      const RangeParams rp = ranged ? range_params(p.assign) : RangeParams::kWait;
      if (rp == RangeParams::kSuperseded) superseded = true;
      if (superseded || Clock::now() - p.received > opt_.params_timeout) {
        // A superseded assignment is of a step the coordinator has finished without it. One
        // whose parameters never arrived is reported, so that its tasks run elsewhere.
        if (!superseded) report_dropped(p.assign);
        pending_.pop_front();
        continue;
      }
      if (!needs_parameters(p.assign.kind)) {
        AssignMsg a = std::move(p.assign);
        pending_.pop_front();
        std::vector<float> none;
        execute(a, none, 0.0);
        if (stop.stopping()) break;
        continue;
      }
      if (ranged) {
        if (rp != RangeParams::kReady) break;
        AssignMsg a = std::move(p.assign);
        pending_.pop_front();
        std::vector<float> buffers;
        if (it != incoming_.end()) {
          buffers = std::move(it->second.tensor.data());
          incoming_.erase(it);
        }
        execute(a, buffers, 0.0);  // execute_shards gathers the ranges
        if (stop.stopping()) break;
        continue;
      }
      if (it == incoming_.end() || !it->second.tensor.complete()) break;
      // The transfer as this worker saw it, on its own clock: from the arrival of the
      // assignment (the coordinator writes it just before the tensor) or of the first
      // parameter chunk, whichever was first, to the last chunk's. Unknown (0) when either was
      // first seen right after a task ran: it may have arrived at any time during the task.
      double transfer_s = 0.0;
      if (!p.seen_after_busy && !it->second.seen_after_busy) {
        const int64_t start_ns = ns_of(std::min(p.received, it->second.first));
        transfer_s = std::max(0.0, static_cast<double>(it->second.complete_ns - start_ns) * 1e-9);
      }
      AssignMsg a = std::move(p.assign);
      pending_.pop_front();
      std::vector<float> tensor = std::move(it->second.tensor.data());
      incoming_.erase(it);
      execute(a, tensor, transfer_s);
      if (stop.stopping()) break;
    }
  }
  spdlog::info("worker {} stopping (signal {})", opt_.id, stop.signal());
}

void Worker::report_dropped(const AssignMsg& a) {
  const double waited = std::chrono::duration<double>(opt_.params_timeout).count();
  const std::string why = std::string(kAssignmentDropped) + "the parameters of step " +
                          std::to_string(a.step) + " (attempt " + std::to_string(a.attempt) +
                          ") were not complete within " + std::to_string(waited) + " s";
  log(a.job_id, SPDLOG_LEVEL_WARN, why);
  try {
    for (int64_t t : a.tasks)
      write_tensor(result_writer_, TensorHeader{a.job_id, opt_.id, a.step, a.attempt, t, {}, why},
                   {});
  } catch (const std::exception& e) {
    spdlog::warn("reporting a dropped assignment: {}", e.what());
  }
}

void Worker::execute(const AssignMsg& a, std::vector<float>& tensor, double params_transfer_s) {
  ran_since_wait_ = true;
  set_state(WorkerState::kBusy, a.job_id);
  auto report_all = [&](const std::string& error) {
    for (int64_t t : a.tasks) {
      TensorHeader h{a.job_id, opt_.id, a.step, a.attempt, t, {}, error};
      write_tensor(result_writer_, h, {});
    }
  };
  try {
    if (fault_ == TestFault::kFail)
      throw std::runtime_error("injected failure (LAOF_TEST_FAULT=fail): cannot run " +
                               to_string(a.kind) + "\n");
    while (fault_ == TestFault::kHang) std::this_thread::sleep_for(std::chrono::seconds(1));
    if (a.kind == TaskKind::kPpoRollout || a.kind == TaskKind::kPpoShard ||
        a.kind == TaskKind::kPpoEval)
      execute_ppo(a, tensor, params_transfer_s);
    else if (needs_parameters(a.kind))
      execute_shards(a, tensor, params_transfer_s);
    else
      execute_tasks(a);
  } catch (const std::exception& e) {
    log(a.job_id, SPDLOG_LEVEL_ERROR, std::string("assignment failed: ") + e.what());
    try {
      report_all(e.what());
    } catch (const std::exception&) {
    }
  }
  set_state(WorkerState::kIdle, "");
}

Worker::CachedRun& Worker::cached_run(const AssignMsg& a) {
  for (auto it = cache_.begin(); it != cache_.end(); ++it)
    if (it->job == a.job_id && it->spec == a.spec_text) {
      if (it != cache_.begin()) {
        CachedRun c = std::move(*it);
        cache_.erase(it);
        cache_.push_front(std::move(c));
      }
      return cache_.front();
    }
  while (cache_.size() >= kCachedRuns) cache_.pop_back();
  const proto::JobSpec spec = jobs::parse_spec(a.spec_text);
  CachedRun c{a.job_id, a.spec_text, nullptr, nullptr, nullptr, nullptr};
  if (spec.has_ppo()) {
    c.ppo = std::make_unique<jobs::PpoContext>(spec);
    c.ppo_model = std::make_unique<jobs::PpoModel>(c.ppo->setup.model, c.ppo->num_actions,
                                                   c.ppo->config, c.ppo->make_env);
  } else if (spec.has_evaluation()) {
    c.run = std::make_unique<jobs::TrainingRun>(
        jobs::training_setup(jobs::evaluation_training_spec(spec)), 1);
    if (!spec.evaluation().checkpoint().empty())  // empty for bc: no stage 1
      c.run->load_parameters(spec.evaluation().checkpoint());
    c.dist =
        std::make_unique<jobs::Distiller>(c.run->model, c.run->trainer.params(),
                                          c.run->trainer.buffers(), *c.run->data, c.run->setup, 1);
  } else {
    c.run = std::make_unique<jobs::TrainingRun>(jobs::training_setup(spec));
  }
  cache_.push_front(std::move(c));
  return cache_.front();
}

// Flow and dataset tasks: up to `threads` tasks side by side, one thread each (a merge of the
// whole dataset uses every thread); each result is reported as soon as it is done, with
// metrics {frames, seconds}.
void Worker::execute_tasks(const AssignMsg& a) {
  if (a.kind == TaskKind::kEvaluateRollout) return execute_rollouts(a);
  const proto::JobSpec spec = jobs::parse_spec(a.spec_text);
  std::function<double(int64_t)> run_one;  // returns the frames
  int per_task_threads = 1;
  const auto require = [&](bool ok, const char* job) {
    if (!ok)
      throw std::invalid_argument(to_string(a.kind) + " task of a job that is not a " + job +
                                  " job");
  };
  switch (a.kind) {
    case TaskKind::kFlowPart: {
      require(spec.has_flow(), "flow");
      flow::single_threaded_opencv();
      run_one = [&spec, s = jobs::flow_settings(spec.flow())](int64_t t) {
        const jobs::FlowPartTask p = jobs::flow_part_task(spec.flow(), t);
        const flow::FlowPart part = flow::process_trajectories(p.file, p.begin, p.end, s);
        flow::write_part_file(flow::part_file_path(p.file, p.begin, p.end), part);
        double frames = 0;
        for (int T : part.T) frames += T;
        return frames;
      };
      break;
    }
    case TaskKind::kFlowMerge: {
      require(spec.has_flow(), "flow");
      flow::single_threaded_opencv();
      run_one = [&spec, s = jobs::flow_settings(spec.flow())](int64_t t) {
        flow::JobOptions o;
        o.settings = s;
        o.threads = 1;
        o.colour_threads = 0;
        o.chunk = jobs::flow_chunk(spec.flow());
        const flow::JobReport r = flow::run_flow_job(jobs::flow_merge_file(spec.flow(), t), o);
        if (!r.failed.empty())
          throw std::runtime_error(r.failed[0].first + ": " + r.failed[0].second);
        return static_cast<double>(r.frames);  // frames computed here (0 when all parts were in)
      };
      break;
    }
    case TaskKind::kDatasetEpisodes: {
      require(spec.has_dataset(), "dataset");
      run_one = [&spec, o = jobs::generate_options(spec.dataset())](int64_t t) {
        const auto [b, e] = jobs::dataset_task_episodes(spec.dataset(), t);
        return static_cast<double>(jobs::record_dataset_part(o, b, e));
      };
      break;
    }
    case TaskKind::kDatasetMerge:
      require(spec.has_dataset(), "dataset");
      per_task_threads = opt_.threads;
      run_one = [&spec, this](int64_t) {
        return static_cast<double>(jobs::merge_dataset(spec.dataset(), opt_.threads).frames);
      };
      break;
    case TaskKind::kFeaturesFile: {
      require(spec.has_features(), "features");
      run_one = [&spec, o = jobs::features_options(spec.features())](int64_t t) {
        features::ExtractOptions one = o;
        one.only_file = static_cast<int>(t);
        return static_cast<double>(
            features::extract_features(spec.features().dataset_dir(), one).frames);
      };
      break;
    }
    case TaskKind::kEvaluate: {
      // Stages 2-3 from a stage-1 checkpoint, on every thread of this worker.
      const proto::JobSpec t = jobs::evaluation_training_spec(spec);
      per_task_threads = opt_.threads;
      run_one = [&spec, t, this](int64_t) {
        jobs::RunOptions o;
        o.out_dir = spec.evaluation().out_dir();
        o.threads = opt_.threads;
        o.stage1_checkpoint = spec.evaluation().checkpoint();
        if (t.training().distill().steps() > 0) {  // distilled across the pool (stage 2 tasks)
          o.policy_checkpoint = jobs::evaluation_policy_file(spec);
          o.remote_rollouts = true;  // evaluate_rollout tasks (evaluation_driver.h)
        }
        const proto::RunSummary sum = jobs::run_training_job(t, o);
        return static_cast<double>(sum.distill_steps());
      };
      break;
    }
    case TaskKind::kTrainShard:
    case TaskKind::kDistillShard:
    case TaskKind::kPpoRollout:
    case TaskKind::kPpoShard:
    case TaskKind::kPpoEval:
    case TaskKind::kEvaluateRollout:
    case TaskKind::kOwnRanges:  // (range commands never reach here: handled on arrival)
    case TaskKind::kApplyRanges:
    case TaskKind::kReleaseRanges:
      break;
  }
  if (!run_one) throw std::invalid_argument("task kind " + to_string(a.kind) + " is not a task");
  run_tasks(a, std::max(1, opt_.threads / per_task_threads), [&](TensorHeader& h) {
    const auto t0 = Clock::now();
    const double frames = run_one(h.task);
    h.metrics = {frames, std::chrono::duration<double>(Clock::now() - t0).count()};
    write_tensor(result_writer_, h, {});
  });
}

void Worker::run_tasks(const AssignMsg& a, int threads,
                       const std::function<void(TensorHeader&)>& task) {
  std::mutex err_mu;
  std::string first_error;
  nn::parallel_for(static_cast<int>(a.tasks.size()), threads, [&](int i) {
    TensorHeader h{a.job_id, opt_.id, a.step, a.attempt, a.tasks[static_cast<size_t>(i)], {}, ""};
    try {
      task(h);
    } catch (const std::exception& e) {
      h.error = e.what();
      try {
        write_tensor(result_writer_, h, {});  // the coordinator learns the task failed, and why
      } catch (const std::exception&) {
      }
      std::lock_guard<std::mutex> lock(err_mu);
      if (first_error.empty()) first_error = e.what();
    }
    std::lock_guard<std::mutex> lock(status_mu_);
    ++status_.tasks_done;
  });
  if (!first_error.empty()) log(a.job_id, SPDLOG_LEVEL_ERROR, "task failed: " + first_error);
}

void Worker::execute_shards(const AssignMsg& a, std::vector<float>& tensor,
                            double params_transfer_s) {
  CachedRun& c = cached_run(a);
  if (c.ppo) throw std::invalid_argument(to_string(a.kind) + " task of a ppo job");
  const bool distill = a.kind == TaskKind::kDistillShard;
  if (distill != static_cast<bool>(c.dist))
    throw std::invalid_argument(to_string(a.kind) + " task of a " +
                                (c.dist ? "evaluation" : "training") + " job");
  const bool ranged = !a.owners.empty();
  if (ranged && (distill || c.run->trainer.local_sgd()))
    throw std::invalid_argument("range owners in an assignment of a job without reduce_ranges");
  if (ranged) tensor = gather_range_params(a, tensor);  // tensor held the buffers
  const nn::ParamStore& store = distill ? c.dist->policy().store : c.run->model.store();
  std::vector<float>& params = distill ? c.dist->params() : c.run->trainer.params();
  std::vector<float>* buffers = distill ? nullptr : &c.run->trainer.buffers();
  // Local SGD: the tensor is the round's state (params | buffers | AdamW m | v), read by
  // every replica; otherwise params | buffers, copied into the model.
  const bool local = !distill && c.run->trainer.local_sgd();
  const auto np = static_cast<uint64_t>(store.params.total());
  const auto nb = static_cast<uint64_t>(buffers ? store.buffers.total() : 0);
  const uint64_t expected = local ? static_cast<uint64_t>(c.run->trainer.state_floats()) : np + nb;
  if (a.param_floats != np || a.buffer_floats != nb || tensor.size() != expected)
    throw std::runtime_error("parameter sizes " + std::to_string(a.param_floats) + "+" +
                             std::to_string(a.buffer_floats) + " (" +
                             std::to_string(tensor.size()) + " floats) do not match the model's " +
                             std::to_string(np) + "+" + std::to_string(nb) + " (" +
                             std::to_string(expected) + ")");
  if (!local) {
    params.assign(tensor.begin(), tensor.begin() + static_cast<std::ptrdiff_t>(np));
    if (buffers) buffers->assign(tensor.begin() + static_cast<std::ptrdiff_t>(np), tensor.end());
  }
  const int n_shards = c.run->setup.train.micro_shards;
  for (int64_t t : a.tasks)
    if (shard_task(t, n_shards).step != a.step)
      throw std::invalid_argument("task " + std::to_string(t) + " is not in step " +
                                  std::to_string(a.step));
  size_t n_metrics = methods::kNumMetrics;
  if (distill) n_metrics = jobs::Distiller::kMetrics;
  if (local) n_metrics = methods::kNumRoundMetrics;
  // The sharded reduction: one slice writer per owner, matched before the tasks run.
  std::vector<nn::FlatRange> spans;
  std::vector<const Entity*> to_owner;
  if (ranged) {
    spans = nn::flat_ranges(static_cast<int64_t>(np), static_cast<int>(a.owners.size()));
    if (static_cast<int>(spans.size()) != c.run->setup.train.reduce_ranges)
      throw std::invalid_argument(std::to_string(spans.size()) +
                                  " range owners for reduce_ranges " +
                                  std::to_string(c.run->setup.train.reduce_ranges));
    // (Evicted here, not in grad_writer: the pointers below must stay valid.)
    if (grad_writers_.size() + a.owners.size() > kMaxGradWriters) grad_writers_.clear();
    for (const std::string& o : a.owners) to_owner.push_back(&grad_writer(o));
  }
  // Up to `threads` tasks at once, one thread each; each result is sent as soon as it is in.
  run_tasks(a, opt_.threads, [&](TensorHeader& h) {
    const int shard = shard_task(h.task, n_shards).shard;
    const auto t0 = Clock::now();
    // One set of gradient / statistics buffers per thread, reused by its tasks (they are as
    // large as the parameters); reset() zeroes and sizes them for this store.
    thread_local nn::ShardBuffers out;
    out.reset(store, n_metrics);
    if (distill)
      c.dist->shard_gradient(a.step, shard, out);
    else if (local)
      c.run->trainer.replica_round(a.step, shard, tensor.data(), out);
    else
      c.run->trainer.shard_gradient(a.step, shard, out);
    h.metrics = out.metrics;
    h.params_transfer_s = params_transfer_s;
    h.compute_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    const size_t n_stats = local ? 0 : out.stats.size();
    if (!ranged) {
      write_tensor(result_writer_, h,
                   {{out.grads.data(), out.grads.size()}, {out.stats.data(), n_stats}});
      count_shard(h.compute_ms, (out.grads.size() + n_stats) * sizeof(float));
      return;
    }
    // Range r of the gradient to r's owner (attempt: the epoch), the statistics and metrics
    // to the coordinator.
    uint64_t sent = 0;
    for (size_t r = 0; r < spans.size(); ++r) {
      TensorHeader g{a.job_id, opt_.id, a.step, a.epoch, h.task, {}, ""};
      g.range = static_cast<int32_t>(r);
      const auto len = static_cast<uint64_t>(spans[r].size());
      write_tensor(*to_owner[r], g, {{out.grads.data() + spans[r].begin, len}});
      if (a.owners[r] != opt_.id) sent += len * sizeof(float);
    }
    write_tensor(result_writer_, h, {{out.stats.data(), n_stats}});
    count_shard(h.compute_ms, sent + n_stats * sizeof(float));
  });
}

}  // namespace laof::service
