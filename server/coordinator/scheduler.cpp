#include "coordinator/scheduler.h"

#include <algorithm>
#include <exception>

namespace laof::service {

void Scheduler::add(const std::vector<int64_t>& tasks) {
  for (int64_t t : tasks)
    if (!done_.count(t) && !in_flight_.count(t)) pending_.insert(t);
}

std::map<std::string, std::vector<int64_t>> Scheduler::assign(const std::vector<WorkerSlot>& live) {
  std::map<std::string, std::vector<int64_t>> out;
  if (live.empty()) return out;
  std::vector<WorkerSlot> ws = live;
  std::sort(ws.begin(), ws.end(),
            [](const WorkerSlot& a, const WorkerSlot& b) { return a.id < b.id; });
  std::map<std::string, int64_t> load;
  for (const auto& [task, w] : in_flight_) ++load[w];
  for (int64_t t : pending_) {
    size_t best = 0;
    for (size_t i = 1; i < ws.size(); ++i) {
      // (load_i + 1) / cap_i < (load_b + 1) / cap_b, compared without division
      const int64_t li = load[ws[i].id] + 1, lb = load[ws[best].id] + 1;
      if (li * std::max(1, ws[best].capacity) < lb * std::max(1, ws[i].capacity)) best = i;
    }
    ++load[ws[best].id];
    in_flight_[t] = ws[best].id;
    out[ws[best].id].push_back(t);
  }
  pending_.clear();
  return out;
}

bool Scheduler::complete(int64_t task) {
  if (done_.count(task)) return false;
  const bool known = in_flight_.erase(task) > 0 || pending_.erase(task) > 0;
  if (!known) return false;
  done_.insert(task);
  return true;
}

std::vector<int64_t> Scheduler::lost(const std::string& worker) {
  std::vector<int64_t> back;
  for (auto it = in_flight_.begin(); it != in_flight_.end();) {
    if (it->second == worker) {
      back.push_back(it->first);
      pending_.insert(it->first);
      it = in_flight_.erase(it);
    } else {
      ++it;
    }
  }
  return back;
}

std::vector<std::string> Scheduler::waiting_for() const {
  std::set<std::string> s;
  for (const auto& [task, w] : in_flight_) s.insert(w);
  return {s.begin(), s.end()};
}

void Scheduler::clear() {
  pending_.clear();
  in_flight_.clear();
  done_.clear();
}

std::vector<SendFailure> assign_and_send(Scheduler& s, const std::vector<WorkerSlot>& live,
                                         const SendTasks& send) {
  std::vector<SendFailure> failed;
  for (const auto& [worker, tasks] : s.assign(live)) {
    try {
      send(worker, tasks);
    } catch (const std::exception& e) {
      failed.push_back({worker, e.what()});
      s.lost(worker);  // pending again; the workers after it are still sent theirs
    }
  }
  return failed;
}

}  // namespace laof::service
