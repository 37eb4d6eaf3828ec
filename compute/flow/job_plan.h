#pragma once
// Step 1 of a flow job (job.h): which files and chunks need work (plan_files), and the part
// file bookkeeping the later steps share (part attributes, usable parts, cleanup). Internal to
// the job (job.cpp, job_stages.cpp, job_writer.cpp).
#include <string>
#include <utility>
#include <vector>

#include "data/dataset.h"
#include "flow/flow_file.h"
#include "flow/job.h"
#include "flow/part.h"
#include "flow/pipeline.h"

namespace laof::flow::detail {

// What the job knows about one file that is not finished yet.
struct FileWork {
  std::string path;
  SourceInfo src;
  data::Attributes want;  // part attributes
  std::vector<std::pair<int, int>> chunks;
  std::vector<size_t> todo;     // chunks to compute; fixed after planning (the reader thread
                                // reads it while the writer updates the fields below)
  std::vector<int> chunk_left;  // trajectories still to compute per chunk
  int chunks_left = 0;
  bool in_memory = false;             // one chunk, merged without a part file
  std::vector<TrajectoryFlow> flows;  // per trajectory of a pending or kept chunk
  std::vector<char> kept;             // per chunk: written as a part and still in flows
  size_t kept_bytes = 0;
  std::vector<int> T, H, W;
  std::string error;
};

// The files of `files` that need work, in order. A finished file is counted in rep.skipped
// (and its leftover parts removed); a file that cannot be inspected goes to rep.failed; the
// chunks with a usable part file are counted in rep.parts_reused and not planned.
std::vector<FileWork> plan_files(const std::vector<std::string>& files, const JobOptions& o,
                                 JobReport& rep);

// The attributes a part of `src` made with settings `s` carries.
data::Attributes part_attributes(const FlowSettings& s, const SourceInfo& src);
// Whether `path` is a part file that is complete and made for this source version and these
// settings (attributes `want`) covering [begin, end); if so and `out` is given, it is read
// into *out. A corrupt or stale part is not usable (it is recomputed).
bool usable_part(const std::string& path, const data::Attributes& want, int begin, int end,
                 FlowPart* out);
// Deletes the part files of `file` and the temporaries of killed part writers, and the parts
// directory when it is left empty.
void remove_parts_of(const std::string& file);
// The chunk of f holding trajectory `index` (-1 if none).
int chunk_of(const FileWork& f, int index);
// A progress line to o.log (if set).
void say(const JobOptions& o, const std::string& s);

}  // namespace laof::flow::detail
