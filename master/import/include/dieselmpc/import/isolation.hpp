// Isolated mode: an FMU's library loaded and run in a child process of its own, the FMI 2.0 calls
// being the protocol between master and child (over a Unix socket pair). The master sees an
// ordinary Fmi2Api; a crash, hang or exit of the FMU's code becomes fmi2Fatal from the call that
// was running, with a log message (through the instance's own logger) naming the call, the
// simulated time and the signal or exit status. Each call waits at most a time limit; a call that
// exceeds it has its process killed. See docs/master.md "Isolated mode".
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <memory>
#include <mutex>
#include <string>

#include "dieselmpc/import/binding.hpp"

namespace dieselmpc::master {

struct RxBuffer;  // isolation.cpp

class IsolatedLibrary {
public:
  // Forks a child that dlopens `so` and binds the 34 functions. Throws ImportError naming `label`
  // when the child cannot load it, crashes or hangs while loading (library constructors run there).
  IsolatedLibrary(const std::filesystem::path& so, std::string label, double call_timeout_seconds);
  ~IsolatedLibrary();  // asks the child to exit; kills it if it does not within a second
  IsolatedLibrary(const IsolatedLibrary&) = delete;
  IsolatedLibrary& operator=(const IsolatedLibrary&) = delete;

  // Proxy functions; valid while this object lives.
  const Fmi2Api& api() const { return api_; }
  pid_t pid() const { return pid_; }
  bool alive() const { return alive_; }

  struct Impl;  // the protocol, in isolation.cpp

private:
  friend struct Impl;
  std::string label_;
  double call_timeout_s_;
  std::mutex call_mutex_;  // one call at a time on the socket (instances may be used from several threads)
  int fd_ = -1;
  pid_t pid_ = -1;
  bool alive_ = false;
  std::string death_;  // what ended the child, once it is gone
  std::string version_, types_platform_;
  std::size_t slot_ = 0;
  std::shared_ptr<RxBuffer> rx_;  // received bytes not yet taken as frames
  Fmi2Api api_;
};

}  // namespace dieselmpc::master
