#include "jobs/dataset_batches.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "envs/tasks.h"
#include "nn/rng.h"

namespace laof::jobs {
namespace {

constexpr uint64_t kLabelledStream = 0x6c6162656cULL;  // "label"
constexpr uint64_t kTestStream = 0x74657374ULL;        // "test"

}  // namespace

std::vector<size_t> choose_labelled(const std::vector<int64_t>& windows, double ratio,
                                    uint64_t seed) {
  if (!(ratio > 0.0)) return {};
  const int64_t total = std::accumulate(windows.begin(), windows.end(), int64_t{0});
  const auto need = static_cast<int64_t>(std::ceil(ratio * static_cast<double>(total) - 1e-9));
  // Fisher-Yates with the counter RNG: the order depends on the seed only.
  std::vector<size_t> order(windows.size());
  std::iota(order.begin(), order.end(), size_t{0});
  nn::CounterRng rng(seed, {kLabelledStream});
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.uniform_index(i)]);
  std::vector<size_t> out;
  int64_t have = 0;
  for (size_t i : order) {
    if (have >= need && !out.empty()) break;
    if (windows[i] == 0) continue;
    out.push_back(i);
    have += windows[i];
  }
  std::sort(out.begin(), out.end());
  return out;
}

BatchData::BatchData(const TrainingSetup& s) : setup_(s) {
  const methods::MethodTraits tr = methods::traits(s.model.method);
  all_labelled_ = methods::every_batch_labelled(tr, s.action_ratio);
  alternate_ = tr.action_decoder && !all_labelled_;
  test_flow_ = tr.flow_input;  // laof_ae's IDM reads the flow: its probe needs it on test windows
  ds_ = std::make_unique<data::Dataset>(data::Dataset::open(s.data.dataset_dir));
  const std::string& dir = ds_->dir();
  if (s.data.test_fraction > 0) {
    const size_t have = ds_->trajectories(s.data.test_split).size();
    if (have > 0)
      throw std::invalid_argument("data.test_fraction " + std::to_string(s.data.test_fraction) +
                                  " splits a dataset without a test split, but " + dir +
                                  " has one (" + std::to_string(have) + " trajectories in '" +
                                  s.data.test_split + "'): remove data.test_fraction");
    try {
      *ds_ = data::Dataset::with_manifest(
          dir, data::split_by_trajectory(ds_->manifest(), s.data.test_fraction, s.data.split_seed));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(dir + ": data.test_fraction: " + e.what());
    }
  }
  auto options = [&](const std::string& split, uint64_t seed) {
    data::WindowOptions o;
    o.split = split;
    o.seed = seed;
    o.flow_field = s.data.flow_field;
    o.require_flow = !s.data.flow_field.empty();
    o.cache_bytes = 1ll << 30;
    return o;
  };
  if (ds_->trajectories(s.data.train_split).empty())
    throw std::runtime_error(dir + ": the split '" + s.data.train_split +
                             "' has no trajectories (data.train_split)");
  try {
    all_ = std::make_unique<data::WindowReader>(*ds_, options(s.data.train_split, s.data_seed));
  } catch (const std::exception& e) {
    const std::string hint = s.data.flow_field.empty()
                                 ? ""
                                 : " (the method needs the flow field '" + s.data.flow_field +
                                       "': run `laof flow extract " + dir + "` first)";
    throw std::runtime_error(std::string(e.what()) + hint);
  }
  if (all_->H() != s.model.image_size || all_->W() != s.model.image_size)
    throw std::invalid_argument("model.image_size " + std::to_string(s.model.image_size) +
                                " does not match the frames of " + dir + " (" +
                                std::to_string(all_->H()) + "x" + std::to_string(all_->W()) + ")");
  if (all_->num_windows() == 0) throw std::runtime_error(dir + ": the train split has no windows");
  action_dim_ = all_->action_dim();
  for (size_t i = 0; i < all_->trajectories().size(); ++i)
    if (!all_->instruction_of(i).empty()) instructions_.push_back(all_->instruction_of(i));
  std::sort(instructions_.begin(), instructions_.end());
  instructions_.erase(std::unique(instructions_.begin(), instructions_.end()), instructions_.end());
  // Labelled subset, by trajectory.
  std::vector<int64_t> per;
  for (size_t i = 0; i < all_->trajectories().size(); ++i) per.push_back(all_->windows_of(i));
  labelled_ = choose_labelled(per, s.action_ratio, s.data_seed);
  if ((alternate_ || all_labelled_) && labelled_.empty())
    throw std::invalid_argument("action_ratio " + std::to_string(s.action_ratio) +
                                " gives no labelled windows in " + dir);
  if (!labelled_.empty()) {
    data::WindowOptions o = options(s.data.train_split, nn::hash_u64(s.data_seed, kLabelledStream));
    o.subset = labelled_;
    labelled_reader_ = std::make_unique<data::WindowReader>(*ds_, o);
  }
  if (!ds_->trajectories(s.data.test_split).empty()) {
    data::WindowOptions o = options(s.data.test_split, nn::hash_u64(s.data_seed, kTestStream));
    o.require_flow = test_flow_;
    test_ = std::make_unique<data::WindowReader>(*ds_, o);
    if (test_->H() != all_->H() || test_->action_dim() != action_dim_)
      throw std::runtime_error(dir + ": the test split's frames or actions differ from train's");
  }
  if (action_dim_ == 0) {
    std::vector<const data::WindowReader*> readers = {all_.get()};
    if (test_) readers.push_back(test_.get());
    int64_t max_label = -1;
    for (const data::WindowReader* r : readers)
      for (size_t i = 0; i < r->trajectories().size(); ++i)
        for (int64_t a : r->labels_of(i)) max_label = std::max(max_label, a);
    try {
      actions_ =
          data::resolve_action_count(s.num_actions, ds_->manifest(),
                                     envs::task_discrete_actions(ds_->manifest().env), max_label);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(dir + ": " + e.what());
    }
    for (const data::WindowReader* r : readers)
      for (size_t i = 0; i < r->trajectories().size(); ++i)
        data::check_labels(r->labels_of(i), actions_, ds_->path_of(r->trajectories()[i]),
                           r->trajectories()[i].group);
  }
}

BatchData::~BatchData() = default;

TrainingSetup BatchData::resolved(const TrainingSetup& s) const {
  TrainingSetup r = s;
  if (s.model.text_dim > 0) {
    if (instructions_.empty())
      throw std::invalid_argument("model.language bag_of_words: dataset " + ds_->dir() +
                                  " has no instructions (only `reach` datasets have them)");
    r.model.instructions = instructions_;
  }
  if (action_dim_ > 0) {
    r.model.action_dim = action_dim_;
  } else {
    r.model.action_dim = 0;
    r.model.num_actions = actions_.count;  // every label was checked against it
  }
  return r;
}

int64_t BatchData::windows(Pool pool) const {
  switch (pool) {
    case Pool::kAll:
      return all_->num_windows();
    case Pool::kLabelled:
      return labelled_reader_ ? labelled_reader_->num_windows() : 0;
    case Pool::kTest:
      return test_ ? test_->num_windows() : 0;
  }
  return 0;
}

data::WindowReader& BatchData::reader(Pool pool) const {
  data::WindowReader* r = pool == Pool::kAll        ? all_.get()
                          : pool == Pool::kLabelled ? labelled_reader_.get()
                                                    : test_.get();
  if (r == nullptr)
    throw std::invalid_argument(std::string("dataset ") + ds_->dir() + " has no " +
                                (pool == Pool::kLabelled
                                     ? "labelled subset (action_ratio 0)"
                                     : "test split '" + setup_.data.test_split +
                                           "' (split it: `laof dataset split " + ds_->dir() +
                                           " --test-fraction F`, or data.test_fraction)"));
  return *r;
}

std::vector<data::Window> BatchData::choose(Pool pool, uint64_t step, uint64_t stream,
                                            int n) const {
  return reader(pool).choose(step, stream, n);
}

std::vector<data::Window> BatchData::windows_up_to(Pool pool, int64_t max, uint64_t stream) const {
  const data::WindowReader& r = reader(pool);
  if (r.num_windows() > max) return r.choose(0, stream, static_cast<int>(max));
  std::vector<data::Window> out;
  for (int64_t i = 0; i < r.num_windows(); ++i) out.push_back(r.window_at(i));
  return out;
}

namespace {
// `max` of the indices 0..total-1 drawn without replacement (a partial Fisher-Yates shuffle
// with CounterRng(stream)), sorted; every index when total <= max.
std::vector<int64_t> without_replacement(int64_t total, int64_t max, uint64_t stream) {
  std::vector<int64_t> idx(static_cast<size_t>(total));
  for (int64_t i = 0; i < total; ++i) idx[static_cast<size_t>(i)] = i;
  if (total <= max) return idx;
  nn::CounterRng rng(stream, {0x6e6f7265ULL});  // "nore"
  for (int64_t i = 0; i < max; ++i) {
    const int64_t j = i + static_cast<int64_t>(rng.uniform_index(static_cast<uint64_t>(total - i)));
    std::swap(idx[static_cast<size_t>(i)], idx[static_cast<size_t>(j)]);
  }
  idx.resize(static_cast<size_t>(max));
  std::sort(idx.begin(), idx.end());
  return idx;
}
}  // namespace

std::vector<data::Window> BatchData::distinct_windows(Pool pool, int64_t max,
                                                      uint64_t stream) const {
  const data::WindowReader& r = reader(pool);
  std::vector<data::Window> out;
  for (int64_t i : without_replacement(r.num_windows(), max > 0 ? max : r.num_windows(), stream))
    out.push_back(r.window_at(i));
  return out;
}

std::vector<data::Window> BatchData::probe_fit_windows(int64_t max, uint64_t stream) const {
  std::vector<char> labelled(all_->trajectories().size(), 0);
  for (size_t t : labelled_) labelled[t] = 1;
  // Windows of the trajectories outside the labelled subset; when every trajectory that has a
  // window is labelled (action_ratio 1, the supervised ceiling), every training window. A
  // trajectory too short for a window (T = 1: leap's frog can die on its first step) counts
  // as neither.
  std::vector<data::Window> pool;
  for (int64_t i = 0; i < all_->num_windows(); ++i) {
    const data::Window w = all_->window_at(i);
    if (!labelled[w.traj]) pool.push_back(w);
  }
  if (pool.empty())
    for (int64_t i = 0; i < all_->num_windows(); ++i) pool.push_back(all_->window_at(i));
  std::vector<data::Window> out;
  for (int64_t i : without_replacement(static_cast<int64_t>(pool.size()), max, stream))
    out.push_back(pool[static_cast<size_t>(i)]);
  return out;
}

methods::Batch BatchData::read(Pool pool, const std::vector<data::Window>& windows) {
  data::WindowBatch wb;
  {
    std::lock_guard<std::mutex> lock(mu_);
    wb = reader(pool).read(windows);
  }
  const int n = wb.n, S = wb.H;
  methods::Batch b;
  if (!instructions_.empty()) {
    const data::WindowReader& r = reader(pool);
    for (const data::Window& w : wb.windows) {
      const std::string& text = r.instruction_of(w.traj);
      const auto it = std::lower_bound(instructions_.begin(), instructions_.end(), text);
      b.instruction.push_back(it != instructions_.end() && *it == text
                                  ? static_cast<int>(it - instructions_.begin())
                                  : -1);
    }
  }
  b.obs_t = nn::Tensor::empty({n, 3, S, S});
  b.obs_t1 = nn::Tensor::empty({n, 3, S, S});
  data::to_nchw_float(wb.obs0.data(), n, S, S, 3, b.obs_t.data());
  data::to_nchw_float(wb.obs1.data(), n, S, S, 3, b.obs_t1.data());
  if (wb.has_flow && (pool != Pool::kTest || test_flow_)) {
    b.flow = nn::Tensor::empty({n, 3, S, S});
    data::to_nchw_float(wb.flow.data(), n, S, S, 3, b.flow.data());
  }
  if (wb.action_dim == 0) {
    b.actions.resize(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) {
      const int64_t a = wb.ta[static_cast<size_t>(i)];
      if (a < 0 || a >= actions_.count)
        throw std::runtime_error(ds_->dir() + ": action " + std::to_string(a) + " outside 0.." +
                                 std::to_string(actions_.count - 1) +
                                 " in a window of trajectory " +
                                 std::to_string(wb.windows[static_cast<size_t>(i)].traj));
      b.actions[static_cast<size_t>(i)] = static_cast<int>(a);
    }
  } else {
    b.actions_cont = nn::Tensor::empty({n, wb.action_dim});
    std::copy(wb.actions.begin(), wb.actions.end(), b.actions_cont.data());
  }
  return b;
}

methods::Batch BatchData::draw(Pool pool, uint64_t step, uint64_t stream, int n) {
  return read(pool, choose(pool, step, stream, n));
}

methods::Batch BatchData::batch(int64_t step, int shard, int n) {
  const bool labelled = all_labelled_ || (alternate_ && step % 2 == 0);
  methods::Batch b = draw(labelled ? Pool::kLabelled : Pool::kAll, static_cast<uint64_t>(step),
                          static_cast<uint64_t>(shard), n);
  b.labelled = labelled;
  return b;
}

methods::BatchSource BatchData::source() {
  return [this](int64_t step, int shard, int n) { return batch(step, shard, n); };
}

}  // namespace laof::jobs
