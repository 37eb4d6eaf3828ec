// DDS samples as any participant on the domain can write them (without DDS Security, or
// from a compromised member): each of the service's wire types filled from the bytes with
// arbitrary strings, counts and sizes, converted and validated as the coordinator, the
// workers and the client do, and tensor chunks that pass validation assembled as both ends
// assemble them.
#include "transport/wire.h"

#include <map>
#include <stdexcept>

#include "fuzz_targets.h"
#include "laof_service.h"

namespace laof::fuzz {
namespace {

using namespace laof::service;

// A sequence whose _length may exceed what the buffer holds would be a Cyclone bug, not an
// input: samples always carry consistent sequences, so the fuzzer picks the contents only.
template <typename T>
struct Seq {
  std::vector<T> v;
  void fill(Bytes& in, size_t max) {
    v.resize(in.upto(max));
    for (T& x : v) x = in.take<T>();
  }
};

void one_sample(Bytes& in, std::map<uint64_t, TensorAssembly>& tensors) {
  std::string a = in.str(300), b = in.str(300), c = in.str(300), d = in.str(64);
  const uint8_t kind = in.take<uint8_t>() % 7;
  switch (kind) {
    case 0: {
      laof_wire_Submit s{a.data(), b.data(), c.data()};
      (void)validate(from_wire(s));
      break;
    }
    case 1: {
      laof_wire_Cancel s{a.data(), b.data()};
      (void)validate(from_wire(s));
      break;
    }
    case 2: {
      laof_wire_WorkerStatus s{};
      s.worker_id = a.data();
      s.host = b.data();
      set_wire_enum(s.state, in.take<int32_t>());  // any value
      s.job_id = d.data();
      s.pid = in.take<int32_t>();
      s.threads = in.take<int32_t>();
      s.tasks_done = in.take<int64_t>();
      (void)validate(from_wire(s));
      break;
    }
    case 3: {
      Seq<int64_t> tasks;
      tasks.fill(in, 300);
      laof_wire_Assign s{};
      s.worker_id = a.data();
      s.job_id = b.data();
      set_wire_enum(s.kind, in.take<int32_t>());
      s.spec_text = c.data();
      s.step = in.take<int64_t>();
      s.attempt = in.take<int64_t>();
      s.param_floats = in.take<uint64_t>();
      s.buffer_floats = in.take<uint64_t>();
      s.tasks._buffer = tasks.v.data();
      s.tasks._length = s.tasks._maximum = static_cast<uint32_t>(tasks.v.size());
      (void)validate(from_wire(s));
      break;
    }
    case 4: {
      laof_wire_JobStatus s{};
      s.job_id = a.data();
      s.request_id = b.data();
      s.name = s.stage = d.data();
      set_wire_enum(s.kind, in.take<int32_t>());
      set_wire_enum(s.state, in.take<int32_t>());
      s.message = s.waiting_for = c.data();
      s.step = in.take<int64_t>();
      (void)validate(from_wire(s));
      laof_wire_JobResult r{};
      r.job_id = a.data();
      set_wire_enum(r.state, in.take<int32_t>());
      r.params_sha256 = r.checkpoint = d.data();
      r.details_json = c.data();
      (void)validate(from_wire(r));
      laof_wire_LogLine l{a.data(), b.data(), in.take<int64_t>(), in.take<int32_t>(), c.data()};
      (void)from_wire(l);
      break;
    }
    default: {  // tensor chunks: parameters (workers) and shard results (coordinator)
      Seq<double> metrics;
      metrics.fill(in, 80);
      laof_wire_TensorChunk s{};
      s.job_id = a.data();
      s.worker_id = b.data();
      s.error = kind == 5 ? d.data() : const_cast<char*>("");
      s.step = in.take<int64_t>();
      s.attempt = in.take<int64_t>();
      s.task = in.take<int64_t>();
      // Sizes near the chunk boundary are the interesting ones; keep tensors small.
      const uint64_t expected = in.upto(3 * kChunkFloats + 1);
      s.chunk = in.take<uint32_t>() % 8;
      s.n_chunks = in.flag() ? chunks_for(expected) : in.take<uint32_t>();
      s.offset = in.flag() ? uint64_t{s.chunk} * kChunkFloats : in.take<uint64_t>();
      s.total_floats = in.flag() ? expected : in.take<uint64_t>();
      const uint64_t n =
          in.flag() ? std::min<uint64_t>(kChunkFloats, expected - std::min(expected, s.offset))
                    : in.upto(2 * kChunkFloats);
      std::vector<float> payload(n, 1.f);
      s.data._buffer = payload.data();
      s.data._length = s.data._maximum = static_cast<uint32_t>(n);
      s.metrics._buffer = metrics.v.data();
      s.metrics._length = s.metrics._maximum = static_cast<uint32_t>(metrics.v.size());
      const ChunkView v = from_wire(s);
      // The worker's check for parameters (total from the sample, bounded), then the
      // coordinator's (total it expects).
      for (const uint64_t total : {v.total_floats, expected}) {
        if (total == 0 || total > kMaxTensorFloats) continue;
        if (!validate(v, total).empty() || !v.error.empty()) continue;
        if (total > 3 * kChunkFloats + 1) continue;  // passed validation; too big to assemble
        auto it = tensors.find(total);
        if (it == tensors.end()) it = tensors.emplace(total, TensorAssembly(total)).first;
        it->second.add(v);
        if (it->second.total() != total) throw std::logic_error("assembly changed size");
      }
      break;
    }
  }
}

}  // namespace

int wire(const uint8_t* data, size_t size) {
  Bytes in(data, size);
  std::map<uint64_t, TensorAssembly> tensors;
  for (int i = 0; i < 16 && in.left() > 0; ++i) one_sample(in, tensors);
  return 0;
}

}  // namespace laof::fuzz
