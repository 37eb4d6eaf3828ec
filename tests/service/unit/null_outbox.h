#pragma once
// An Outbox (coordinator/job_driver.h) that sends nothing and numbers attempts 1, 2, ...:
// drivers and steps under test run without DDS.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "coordinator/job_driver.h"

namespace laof::service {

class NullOutbox : public Outbox {
 public:
  void send_assign(const std::string&, const AssignMsg&) override {}
  void send_tensor(const std::string&, const TensorHeader&,
                   const std::vector<std::pair<const float*, uint64_t>>&) override {}
  int64_t next_attempt() override { return ++attempt_; }

 private:
  int64_t attempt_ = 0;
};

}  // namespace laof::service
