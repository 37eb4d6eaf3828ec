#include "data/window_reader.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "nn/rng.h"

namespace laof::data {

void to_nchw_float(const uint8_t* nhwc, int n, int H, int W, int C, float* nchw) {
  const size_t plane = static_cast<size_t>(H) * W;
  for (int b = 0; b < n; ++b) {
    const uint8_t* in = nhwc + static_cast<size_t>(b) * plane * C;
    float* out = nchw + static_cast<size_t>(b) * plane * C;
    for (size_t p = 0; p < plane; ++p)
      for (int c = 0; c < C; ++c)
        out[static_cast<size_t>(c) * plane + p] = static_cast<float>(in[p * C + c]) / 255.f - 0.5f;
  }
}

// Open files, least recently used closed first.
class WindowReader::FileCache {
 public:
  const TrajectoryFileReader& get(const std::string& path) {
    for (auto it = open_.begin(); it != open_.end(); ++it)
      if (it->first == path) {
        open_.splice(open_.begin(), open_, it);
        return open_.front().second;
      }
    open_.emplace_front(path, TrajectoryFileReader(path));
    while (open_.size() > kMaxOpen) open_.pop_back();
    return open_.front().second;
  }

 private:
  static constexpr size_t kMaxOpen = 8;
  std::list<std::pair<std::string, TrajectoryFileReader>> open_;
};

namespace {

unsigned flow_bit(const std::string& f) {
  if (f.empty()) return 0;
  if (f == "obs_sam") return kObsSam;
  if (f == "obs_of") return kObsOf;
  throw std::invalid_argument("WindowReader: flow_field must be 'obs_sam', 'obs_of' or ''");
}

}  // namespace

WindowReader::WindowReader(const Dataset& ds, WindowOptions opts)
    : ds_(ds), opts_(std::move(opts)), files_(std::make_unique<FileCache>()) {
  const unsigned fbit = flow_bit(opts_.flow_field);
  if (opts_.num_shards < 1 || opts_.shard < 0 || opts_.shard >= opts_.num_shards)
    throw std::invalid_argument("WindowReader: shard " + std::to_string(opts_.shard) + " of " +
                                std::to_string(opts_.num_shards) + " is out of range");
  if (opts_.cache_bytes < 0) throw std::invalid_argument("WindowReader: cache_bytes < 0");
  std::vector<TrajectoryRef> all = ds_.trajectories(opts_.split);
  const std::string what = ds_.dir() + " (split '" + opts_.split + "')";
  if (!opts_.subset.empty()) {
    std::vector<TrajectoryRef> picked;
    for (size_t i : opts_.subset) {
      if (i >= all.size())
        throw std::invalid_argument("WindowReader: subset index " + std::to_string(i) + " but " +
                                    what + " has " + std::to_string(all.size()) + " trajectories");
      picked.push_back(all[i]);
    }
    all = std::move(picked);
  }
  if (all.empty()) throw std::runtime_error(what + ": no trajectories");
  const size_t N = all.size(), S = static_cast<size_t>(opts_.num_shards);
  const size_t s = static_cast<size_t>(opts_.shard);
  const size_t lo = s * N / S, hi = (s + 1) * N / S;
  if (lo == hi)
    throw std::runtime_error(what + ": shard " + std::to_string(s) + " of " + std::to_string(S) +
                             " gets no trajectories (there are " + std::to_string(N) + ")");
  trajs_.assign(all.begin() + static_cast<std::ptrdiff_t>(lo),
                all.begin() + static_cast<std::ptrdiff_t>(hi));
  small_.resize(trajs_.size());
  prefix_.assign(trajs_.size() + 1, 0);
  for (size_t i = 0; i < trajs_.size(); ++i) {
    const TrajectoryRef& r = trajs_[i];
    const std::string path = ds_.path_of(r);
    touched_.emplace(path, r.group);
    const TrajectoryFileReader& f = files_->get(path);
    const GroupInfo gi = f.inspect(r.group);
    Trajectory t = f.read(r.group, kActions | kDone);
    const std::string where = path + ": group '" + r.group + "'";
    if (t.T != r.T)
      throw std::runtime_error(where + ", field 'obs': T = " + std::to_string(t.T) +
                               " but the manifest says " + std::to_string(r.T));
    if (i == 0) {
      H_ = t.H;
      W_ = t.W;
      action_dim_ = t.ta.empty() ? t.action_dim : 0;
    } else if (t.H != H_ || t.W != W_) {
      throw std::runtime_error(where + ", field 'obs': frames are " + std::to_string(t.H) + "x" +
                               std::to_string(t.W) + ", others " + std::to_string(H_) + "x" +
                               std::to_string(W_));
    } else if ((t.ta.empty() ? t.action_dim : 0) != action_dim_) {
      throw std::runtime_error(where + ", field '" + std::string(action_dim_ ? "actions" : "ta") +
                               "': action kind differs from the other trajectories");
    }
    Small& sm = small_[i];
    sm.T = t.T;
    if (action_dim_ == 0)
      sm.ta = std::move(t.ta);
    else
      sm.actions = std::move(t.actions);
    sm.has_flow = fbit != 0 && gi.has(opts_.flow_field);
    if (auto it = gi.attributes.find("instruction"); it != gi.attributes.end())
      sm.instruction = it->second;
    if (opts_.require_flow && !sm.has_flow)
      throw std::runtime_error(where + ", field '" + opts_.flow_field +
                               "': missing (run the flow job)");
    for (int k = 0; k + 1 < t.T; ++k)
      if (t.done[static_cast<size_t>(k)]) sm.all_valid = false;
    if (sm.all_valid) {
      sm.windows = t.T - 1;
    } else {
      for (int k = 0; k + 1 < t.T; ++k)
        if (!t.done[static_cast<size_t>(k)]) sm.valid.push_back(k);
      sm.windows = static_cast<int64_t>(sm.valid.size());
    }
    prefix_[i + 1] = prefix_[i] + sm.windows;
  }
  total_ = prefix_.back();
  if (total_ == 0)
    throw std::runtime_error(what + ": shard " + std::to_string(s) +
                             " has no windows (every trajectory has T < 2)");
}

WindowReader::~WindowReader() = default;

Window WindowReader::window_at(int64_t i) const {
  if (i < 0 || i >= total_) throw std::out_of_range("WindowReader: window index out of range");
  const auto it = std::upper_bound(prefix_.begin(), prefix_.end(), i);
  const auto traj = static_cast<size_t>(it - prefix_.begin() - 1);
  const int64_t k = i - prefix_[traj];
  const Small& sm = small_[traj];
  return {traj, sm.all_valid ? static_cast<int>(k) : sm.valid[static_cast<size_t>(k)]};
}

std::vector<Window> WindowReader::choose(uint64_t step, uint64_t stream, int count) const {
  if (count < 0) throw std::invalid_argument("WindowReader: negative count");
  nn::CounterRng rng(opts_.seed, {step, static_cast<uint64_t>(opts_.shard), stream});
  std::vector<Window> out;
  out.reserve(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i)
    out.push_back(
        window_at(static_cast<int64_t>(rng.uniform_index(static_cast<uint64_t>(total_)))));
  return out;
}

const WindowReader::Images* WindowReader::cached(size_t traj) {
  if (auto it = cache_.find(traj); it != cache_.end()) {
    ++hits_;
    lru_.splice(lru_.begin(), lru_, it->second.second);
    return &it->second.first;
  }
  const Small& sm = small_[traj];
  const int64_t bytes = static_cast<int64_t>(sm.T) * H_ * W_ * 3 * (sm.has_flow ? 2 : 1);
  if (bytes > opts_.cache_bytes) return nullptr;
  ++misses_;
  const TrajectoryRef& r = trajs_[traj];
  const unsigned fields = kObs | (sm.has_flow ? flow_bit(opts_.flow_field) : 0u);
  Trajectory t = files_->get(ds_.path_of(r)).read(r.group, fields);
  Images im;
  im.obs = std::move(t.obs);
  if (sm.has_flow) im.flow = std::move(opts_.flow_field == "obs_sam" ? t.obs_sam : t.obs_of);
  im.bytes = bytes;
  while (!lru_.empty() && cached_bytes_ + bytes > opts_.cache_bytes) {
    const size_t victim = lru_.back();
    lru_.pop_back();
    cached_bytes_ -= cache_.at(victim).first.bytes;
    cache_.erase(victim);
  }
  lru_.push_front(traj);
  cached_bytes_ += bytes;
  auto [it, ok] = cache_.emplace(traj, std::make_pair(std::move(im), lru_.begin()));
  (void)ok;
  return &it->second.first;
}

void WindowReader::read_pair(size_t traj, int t, uint8_t* o0, uint8_t* o1, uint8_t* fl) {
  const size_t fb = static_cast<size_t>(H_) * W_ * 3;
  if (const Images* im = cached(traj)) {
    std::memcpy(o0, im->obs.data() + static_cast<size_t>(t) * fb, fb);
    std::memcpy(o1, im->obs.data() + static_cast<size_t>(t + 1) * fb, fb);
    if (fl != nullptr) std::memcpy(fl, im->flow.data() + static_cast<size_t>(t) * fb, fb);
    return;
  }
  // Too big for the cache: read just the frames.
  const TrajectoryRef& r = trajs_[traj];
  const TrajectoryFileReader& f = files_->get(ds_.path_of(r));
  std::vector<uint8_t> two(2 * fb);
  f.read_frames(r.group, "obs", t, 2, two.data());
  std::memcpy(o0, two.data(), fb);
  std::memcpy(o1, two.data() + fb, fb);
  if (fl != nullptr) f.read_frames(r.group, opts_.flow_field, t, 1, fl);
}

WindowBatch WindowReader::read(const std::vector<Window>& windows) {
  WindowBatch b;
  b.n = static_cast<int>(windows.size());
  b.H = H_;
  b.W = W_;
  b.action_dim = action_dim_;
  b.windows = windows;
  b.has_flow = !opts_.flow_field.empty();
  for (const Window& w : windows) {
    if (w.traj >= trajs_.size() || w.t < 0 || w.t + 1 >= small_[w.traj].T)
      throw std::out_of_range("WindowReader: window outside the shard's trajectories");
    b.has_flow &= small_[w.traj].has_flow;
  }
  const size_t fb = static_cast<size_t>(H_) * W_ * 3, n = windows.size();
  b.obs0.resize(n * fb);
  b.obs1.resize(n * fb);
  if (b.has_flow) b.flow.resize(n * fb);
  if (action_dim_ == 0)
    b.ta.resize(n);
  else
    b.actions.resize(n * static_cast<size_t>(action_dim_));
  for (size_t i = 0; i < n; ++i) {
    const Window& w = windows[i];
    const Small& sm = small_[w.traj];
    read_pair(w.traj, w.t, b.obs0.data() + i * fb, b.obs1.data() + i * fb,
              b.has_flow ? b.flow.data() + i * fb : nullptr);
    if (action_dim_ == 0) {
      b.ta[i] = sm.ta[static_cast<size_t>(w.t)];
    } else {
      const auto A = static_cast<size_t>(action_dim_);
      std::copy_n(sm.actions.begin() + static_cast<std::ptrdiff_t>(static_cast<size_t>(w.t) * A), A,
                  b.actions.begin() + static_cast<std::ptrdiff_t>(i * A));
    }
  }
  return b;
}

}  // namespace laof::data
