#include "flow/job_writer.h"

#include <exception>
#include <stdexcept>
#include <utility>

namespace laof::flow::detail {

void JobWriter::handle(Event& ev) {
  FileWork& f = work_[ev.file];
  if (!f.error.empty()) return;
  try {
    if (ev.kind == Event::Kind::kError) {
      fail_file(f, ev.error);
      return;
    }
    if (ev.kind == Event::Kind::kResult && !add_result(f, ev)) return;
    merge(f);  // kNoWork, or the last chunk is in
    release(f);
  } catch (const std::exception& e) {
    fail_file(f, e.what());
  }
}

bool JobWriter::add_result(FileWork& f, Event& ev) {
  const size_t i = static_cast<size_t>(ev.index);
  f.flows[i] = std::move(ev.flow);
  f.T[i] = ev.T;
  f.H[i] = ev.H;
  f.W[i] = ev.W;
  rep_.trajectories += 1;
  rep_.frames += ev.T;
  const int c = chunk_of(f, ev.index);
  if (--f.chunk_left[static_cast<size_t>(c)] > 0) return false;
  ++rep_.parts_computed;
  --f.chunks_left;
  if (!f.in_memory) commit_chunk(f, c);
  return f.chunks_left <= 0;
}

void JobWriter::commit_chunk(FileWork& f, int c) {
  const auto [b, e] = f.chunks[static_cast<size_t>(c)];
  FlowPart part;
  part.attributes = f.want;
  part.begin = b;
  part.end = e;
  for (int k = b; k < e; ++k) {
    const size_t kk = static_cast<size_t>(k);
    part.groups.push_back(f.src.groups[kk]);
    part.T.push_back(f.T[kk]);
    part.H.push_back(f.H[kk]);
    part.W.push_back(f.W[kk]);
    part.flows.push_back(std::move(f.flows[kk]));
  }
  write_part_file(part_file_path(f.path, b, e), part);
  size_t bytes = 0;
  for (const TrajectoryFlow& tf : part.flows) bytes += 2 * tf.obs_of.size();
  if (kept_bytes_ + bytes <= kKeepBytes) {
    for (int k = b; k < e; ++k)
      f.flows[static_cast<size_t>(k)] = std::move(part.flows[static_cast<size_t>(k - b)]);
    f.kept[static_cast<size_t>(c)] = 1;
    f.kept_bytes += bytes;
    kept_bytes_ += bytes;
  }
}

void JobWriter::merge(FileWork& f) {
  int loaded = -1;
  FlowPart current;
  auto flow_of = [&](size_t i) -> const TrajectoryFlow& {
    const int c = chunk_of(f, static_cast<int>(i));
    if (f.in_memory || f.kept[static_cast<size_t>(c)]) return f.flows[i];
    if (loaded != c) {
      const auto [b, e] = f.chunks[static_cast<size_t>(c)];
      const std::string path = part_file_path(f.path, b, e);
      if (!usable_part(path, f.want, b, e, &current))
        throw std::runtime_error(path + ": flow part vanished or changed");
      loaded = c;
    }
    return current.flows[i - static_cast<size_t>(current.begin)];
  };
  write_flow_outputs(f.src, flow_of, o_.settings.attributes());
  remove_parts_of(f.path);
  ++rep_.written;
  say(o_, f.path + ": wrote obs_of, obs_sam, mask_nums for " + std::to_string(f.src.groups.size()) +
              " trajectories (" + o_.settings.describe() + ")");
}

void JobWriter::fail_file(FileWork& f, const std::string& msg) {
  if (!f.error.empty()) return;
  f.error = msg;
  rep_.failed.emplace_back(f.path, msg);
  say(o_, f.path + ": FAILED: " + msg);
  release(f);
}

void JobWriter::release(FileWork& f) {
  std::vector<TrajectoryFlow>().swap(f.flows);
  kept_bytes_ -= f.kept_bytes;
  f.kept_bytes = 0;
}

}  // namespace laof::flow::detail
