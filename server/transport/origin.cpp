#include "transport/origin.h"

#include <utility>

namespace laof::service {
namespace {

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

bool partition_safe_id(const std::string& id) {
  if (id.empty() || id.size() > 256) return false;
  for (char c : id)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
          c == '-' || c == '.' || c == ':' || c == '@'))
      return false;
  return true;
}

const Origins::Writer& Origins::writer(dds_entity_t reader, dds_instance_handle_t handle) {
  if (auto it = writers_.find(handle); it != writers_.end()) return it->second;
  if (writers_.size() > 4096) writers_.clear();  // writers come and go; handles are not reused
  Writer w;
  if (dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, handle)) {
    w.known = true;
    uint32_t n = 0;
    char** names = nullptr;
    if (ep->qos != nullptr && dds_qget_partition(ep->qos, &n, &names)) {
      const std::string from = ns_ + ".from.", coord = ns_ + ".coord.";
      for (uint32_t k = 0; k < n; ++k) {
        const std::string name = names[k] != nullptr ? names[k] : "";
        if (name.size() > from.size() && name.compare(0, from.size(), from) == 0)
          w.from.push_back(name.substr(from.size()));
        if (name.size() > coord.size() && name.compare(0, coord.size(), coord) == 0)
          w.coord.push_back(name.substr(coord.size()));
        dds_free(names[k]);
      }
      dds_free(names);
    }
    dds_builtintopic_free_endpoint(ep);
  }
  static const Writer kUnknown;
  if (!w.known) return kUnknown;  // not cached: it may match later
  return writers_[handle] = std::move(w);
}

std::string Origins::refusal(dds_entity_t reader, const dds_sample_info_t& info, bool coord,
                             const std::string& id) {
  const Writer& w = writer(reader, info.publication_handle);
  if (!w.known) {
    if (!info.valid_data) return "";
    return bind_ ? "its writer is not (or no longer) matched, so it cannot be bound to '" + id +
                       "' (--bind-ids)"
                 : "";
  }
  const std::vector<std::string>& ids = coord ? w.coord : w.from;
  const std::string where = ns_ + (coord ? ".coord.<id>" : ".from.<id>");
  if (ids.empty())
    return bind_
               ? "its writer has no partition " + where + " binding it to '" + id + "' (--bind-ids)"
               : "";
  if (ids.size() > 1) return "its writer names several ids (" + joined(ids) + ") in " + where;
  if (ids[0] != id)
    return "it claims '" + id + "' but was written in the partition of '" + ids[0] + "'";
  return "";
}

}  // namespace laof::service
