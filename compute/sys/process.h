#pragma once
// Child processes for tests, `laof bench service` and deploy scripts' callers: spawn with
// output to a log file, signal, wait with a deadline; the destructor kills (-9) and reaps a
// child that is still running, so a failing test never leaves processes behind.
#include <sys/types.h>

#include <chrono>
#include <string>
#include <vector>

namespace laof::sys {

class Child {
 public:
  Child() = default;
  // argv[0] is the program path. stdout and stderr go to log_path (appended). `env` entries
  // ("NAME=value") are added to (or replace those of) this process's environment.
  static Child spawn(const std::vector<std::string>& argv, const std::string& log_path,
                     const std::vector<std::string>& env = {});
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  Child(Child&& o) noexcept;
  Child& operator=(Child&& o) noexcept;
  ~Child();
  pid_t pid() const { return pid_; }
  bool running();
  void signal(int sig);
  // Waits for exit; returns the exit code (128 + signal if killed), or -1 on timeout.
  int wait(std::chrono::milliseconds timeout);

 private:
  pid_t pid_ = -1;
  int status_ = -1;
};

// Path of a program installed next to this executable (same directory, or the build tree's
// ../server and ../workers), else the bare name (found through PATH).
std::string find_program(const std::string& name);

}  // namespace laof::sys
