#include "dieselmpc/import/isolation.hpp"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <optional>
#include <type_traits>
#include <map>
#include <mutex>
#include <set>
#include <utility>
#include <vector>

#include "dieselmpc/import/archive.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::master {

namespace {

// ---- wire format -------------------------------------------------------------------------------
// A frame is a u32 length and that many bytes; the first byte is the kind. Requests carry the
// arguments of one FMI call, replies its status and outputs, log frames what the FMU logged while
// the call ran. Everything the child sends is untrusted: the reader checks every length.

enum Kind : std::uint8_t { kReady = 1, kLoadFailed, kReply, kLog, kRequest };
enum Op : std::uint8_t {
  opSetDebugLogging = 1, opInstantiate, opFreeInstance, opSetupExperiment, opEnterInit, opExitInit, opTerminate,
  opReset, opGetReal, opGetInteger, opGetBoolean, opGetString, opSetReal, opSetInteger, opSetBoolean, opSetString,
  opGetState, opSetState, opFreeState, opStateSize, opSerialize, opDeserialize, opDirectionalDerivative,
  opSetInputDerivatives, opGetOutputDerivatives, opDoStep, opCancelStep, opGetStatus, opGetRealStatus,
  opGetIntegerStatus, opGetBooleanStatus, opGetStringStatus, opQuit
};

const char* op_name(std::uint8_t op) {
  static const char* const names[] = {
      "?", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance", "fmi2SetupExperiment",
      "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
      "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
      "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
      "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
      "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep",
      "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
      "exit"};
  return op < sizeof names / sizeof names[0] ? names[op] : "?";
}

constexpr std::uint32_t kMaxFrameBytes = 1u << 30;  // a serialized FMU state is the largest payload

struct ProtocolError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Writer {
  std::string b = std::string(4, '\0');  // room for the length
  template <class T>
  Writer& pod(const T& v) {
    b.append(reinterpret_cast<const char*>(&v), sizeof v);
    return *this;
  }
  Writer& bytes(const void* p, std::size_t n) {
    pod(static_cast<std::uint64_t>(n));
    if (n) b.append(static_cast<const char*>(p), n);
    return *this;
  }
  Writer& str(const char* s) {  // NULL and "" differ in FMI: a flag byte tells them apart
    pod(static_cast<std::uint8_t>(s != nullptr));
    return s ? bytes(s, std::strlen(s)) : *this;
  }
  template <class T>
  Writer& array(const T* p, std::size_t n) { return bytes(p, n * sizeof(T)); }
  const std::string& frame() {
    const auto n = static_cast<std::uint32_t>(b.size() - 4);
    std::memcpy(b.data(), &n, 4);
    return b;
  }
};

struct Reader {
  const std::string& b;
  std::size_t pos = 0;
  void need(std::uint64_t n) const {
    if (n > b.size() - pos) throw ProtocolError("truncated message");
  }
  template <class T>
  T pod() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, b.data() + pos, sizeof v);
    pos += sizeof v;
    return v;
  }
  std::string bytes() {
    const auto n = pod<std::uint64_t>();
    need(n);
    std::string s(b.data() + pos, n);
    pos += n;
    return s;
  }
  std::pair<bool, std::string> str() {
    const bool present = pod<std::uint8_t>() != 0;
    return {present, present ? bytes() : std::string()};
  }
  template <class T>
  std::vector<T> array(std::size_t expected_count) {
    const std::string s = bytes();
    if (s.size() != expected_count * sizeof(T)) throw ProtocolError("array of the wrong length");
    std::vector<T> v(expected_count);
    if (!s.empty()) std::memcpy(v.data(), s.data(), s.size());
    return v;
  }
};

bool send_all(int fd, const std::string& data) {
  std::size_t done = 0;
  while (done < data.size()) {
    ssize_t n = ::send(fd, data.data() + done, data.size() - done, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// Bytes received and not yet taken as frames. Each side reads as much as is there in one recv, so a
// call costs one send and one recv per side (the round trip is the price of isolation).
}  // namespace

struct RxBuffer {
  std::string data;
  std::size_t start = 0;
};

namespace {

// The next frame, reading more as needed; false on EOF/error, or (with a deadline: the master's
// side, whose socket has SO_RCVTIMEO so that a blocked recv wakes up to look) on timeout, then
// *timed_out is set. Throws ProtocolError on an impossible length.
bool recv_frame(int fd, RxBuffer& rx, std::string& frame, const std::chrono::steady_clock::time_point* deadline,
                bool* timed_out) {
  for (;;) {
    const std::size_t avail = rx.data.size() - rx.start;
    if (avail >= 4) {
      std::uint32_t n = 0;
      std::memcpy(&n, rx.data.data() + rx.start, 4);
      if (n == 0 || n > kMaxFrameBytes) throw ProtocolError("message of " + std::to_string(n) + " bytes");
      if (avail - 4 >= n) {
        frame.assign(rx.data, rx.start + 4, n);
        rx.start += 4 + std::size_t{n};
        if (rx.start == rx.data.size()) {
          rx.data.clear();
          rx.start = 0;
        }
        return true;
      }
    }
    if (deadline && std::chrono::steady_clock::now() >= *deadline) {
      *timed_out = true;
      return false;
    }
    if (rx.start > 0) {
      rx.data.erase(0, rx.start);
      rx.start = 0;
    }
    char chunk[1 << 16];
    const ssize_t r = ::recv(fd, chunk, sizeof chunk, 0);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0 && deadline && (errno == EAGAIN || errno == EWOULDBLOCK)) continue;  // SO_RCVTIMEO: look at the clock
    if (r <= 0) return false;
    rx.data.append(chunk, static_cast<std::size_t>(r));
  }
}

// ---- the child ---------------------------------------------------------------------------------

int g_child_fd = -1;

void child_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                  fmi2String message, ...) {
  std::vector<char> text(1 << 16);
  text[0] = '\0';
  if (message) {
    va_list ap;
    va_start(ap, message);
    std::vsnprintf(text.data(), text.size(), message, ap);
    va_end(ap);
  }
  Writer w;
  w.pod(kLog).pod(reinterpret_cast<std::uint64_t>(env)).pod(static_cast<std::int32_t>(status));
  w.str(instance).str(category).str(text.data());
  if (!send_all(g_child_fd, w.frame())) ::_exit(3);
}

template <class T>
T* as_ptr(std::uint64_t v) { return reinterpret_cast<T*>(static_cast<std::uintptr_t>(v)); }
std::uint64_t as_u64(const void* p) { return static_cast<std::uint64_t>(reinterpret_cast<std::uintptr_t>(p)); }

[[noreturn]] void serve(int fd, const std::filesystem::path& so) {
  g_child_fd = fd;
  std::unique_ptr<SharedLibrary> lib;
  Fmi2Api a;
  try {
    lib = std::make_unique<SharedLibrary>(so);
    a = lib->bind();
  } catch (const std::exception& e) {
    Writer w;
    w.pod(kLoadFailed).str(e.what());
    send_all(fd, w.frame());
    ::_exit(2);
  }
  {
    Writer w;
    w.pod(kReady).str(a.getVersion ? a.getVersion() : nullptr).str(a.getTypesPlatform ? a.getTypesPlatform() : nullptr);
    if (!send_all(fd, w.frame())) ::_exit(3);
  }
  std::map<fmi2Component, std::unique_ptr<fmi2CallbackFunctions>> callbacks;  // alive until FreeInstance
  std::string frame;
  RxBuffer rx;
  for (;;) {
    try {
      if (!recv_frame(fd, rx, frame, nullptr, nullptr)) ::_exit(0);  // the master is gone
      Reader in{frame};
      if (in.pod<std::uint8_t>() != kRequest) ::_exit(4);
      const auto op = in.pod<std::uint8_t>();
      if (op == opQuit) ::_exit(0);
      Writer out;
      out.pod(kReply);
      auto status = [&](fmi2Status s) { out.pod(static_cast<std::int32_t>(s)); };
      if (op == opInstantiate) {
        const auto env = in.pod<std::uint64_t>();
        auto name = in.str(), guid = in.str(), uri = in.str();
        const auto type = in.pod<std::int32_t>();
        const auto visible = in.pod<std::int32_t>(), logging = in.pod<std::int32_t>();
        auto cb = std::make_unique<fmi2CallbackFunctions>(
            fmi2CallbackFunctions{child_logger, std::calloc, std::free, nullptr, as_ptr<void>(env)});
        fmi2Component c = a.instantiate(name.first ? name.second.c_str() : nullptr, static_cast<fmi2Type>(type),
                                        guid.first ? guid.second.c_str() : nullptr, uri.first ? uri.second.c_str() : nullptr,
                                        cb.get(), visible, logging);
        if (c) callbacks[c] = std::move(cb);
        out.pod(as_u64(c));
      } else {
        fmi2Component c = as_ptr<void>(in.pod<std::uint64_t>());
        switch (op) {
          case opSetDebugLogging: {
            const auto on = in.pod<std::int32_t>();
            const auto n = in.pod<std::uint64_t>();
            std::vector<std::string> cats;
            std::vector<fmi2String> ptrs;
            for (std::uint64_t k = 0; k < n; ++k) cats.push_back(in.str().second);
            for (const auto& s : cats) ptrs.push_back(s.c_str());
            status(a.setDebugLogging(c, on, ptrs.size(), ptrs.data()));
            break;
          }
          case opFreeInstance:
            a.freeInstance(c);
            callbacks.erase(c);
            status(fmi2OK);
            break;
          case opSetupExperiment: {
            const auto tol_defined = in.pod<std::int32_t>();
            const auto tol = in.pod<double>(), start = in.pod<double>();
            const auto stop_defined = in.pod<std::int32_t>();
            const auto stop = in.pod<double>();
            status(a.setupExperiment(c, tol_defined, tol, start, stop_defined, stop));
            break;
          }
          case opEnterInit: status(a.enterInitializationMode(c)); break;
          case opExitInit: status(a.exitInitializationMode(c)); break;
          case opTerminate: status(a.terminate(c)); break;
          case opReset: status(a.reset(c)); break;
          case opCancelStep: status(a.cancelStep(c)); break;
          case opGetReal: case opGetInteger: case opGetBoolean: case opGetString: {
            const auto n = in.pod<std::uint64_t>();
            const auto vr = in.array<fmi2ValueReference>(n);
            if (op == opGetReal) {
              std::vector<double> v(n);
              status(a.getReal(c, vr.data(), n, v.data()));
              out.array(v.data(), n);
            } else if (op == opGetString) {
              std::vector<fmi2String> v(n, nullptr);
              status(a.getString(c, vr.data(), n, v.data()));
              for (auto s : v) out.str(s);
            } else {
              std::vector<std::int32_t> v(n);
              status((op == opGetInteger ? a.getInteger : a.getBoolean)(c, vr.data(), n, v.data()));
              out.array(v.data(), n);
            }
            break;
          }
          case opSetReal: case opSetInteger: case opSetBoolean: case opSetString: {
            const auto n = in.pod<std::uint64_t>();
            const auto vr = in.array<fmi2ValueReference>(n);
            if (op == opSetReal) {
              status(a.setReal(c, vr.data(), n, in.array<double>(n).data()));
            } else if (op == opSetString) {
              std::vector<std::pair<bool, std::string>> s;
              std::vector<fmi2String> p;
              for (std::uint64_t k = 0; k < n; ++k) s.push_back(in.str());
              for (const auto& x : s) p.push_back(x.first ? x.second.c_str() : nullptr);
              status(a.setString(c, vr.data(), n, p.data()));
            } else {
              status((op == opSetInteger ? a.setInteger : a.setBoolean)(c, vr.data(), n, in.array<std::int32_t>(n).data()));
            }
            break;
          }
          case opGetState: {
            fmi2FMUstate s = as_ptr<void>(in.pod<std::uint64_t>());
            status(a.getFMUstate(c, &s));
            out.pod(as_u64(s));
            break;
          }
          case opSetState: status(a.setFMUstate(c, as_ptr<void>(in.pod<std::uint64_t>()))); break;
          case opFreeState: {
            fmi2FMUstate s = as_ptr<void>(in.pod<std::uint64_t>());
            status(a.freeFMUstate(c, &s));
            break;
          }
          case opStateSize: {
            std::size_t size = 0;
            status(a.serializedFMUstateSize(c, as_ptr<void>(in.pod<std::uint64_t>()), &size));
            out.pod(static_cast<std::uint64_t>(size));
            break;
          }
          case opSerialize: {
            fmi2FMUstate s = as_ptr<void>(in.pod<std::uint64_t>());
            const auto size = in.pod<std::uint64_t>();
            if (size > kMaxFrameBytes / 2) ::_exit(4);
            std::vector<fmi2Byte> bytes(size);
            status(a.serializeFMUstate(c, s, bytes.data(), size));
            out.bytes(bytes.data(), bytes.size());
            break;
          }
          case opDeserialize: {
            const std::string bytes = in.bytes();
            fmi2FMUstate s = nullptr;
            status(a.deSerializeFMUstate(c, bytes.data(), bytes.size(), &s));
            out.pod(as_u64(s));
            break;
          }
          case opDirectionalDerivative: {
            const auto nu = in.pod<std::uint64_t>(), nk = in.pod<std::uint64_t>();
            const auto vu = in.array<fmi2ValueReference>(nu), vk = in.array<fmi2ValueReference>(nk);
            const auto dk = in.array<double>(nk);
            std::vector<double> du(nu);
            status(a.getDirectionalDerivative(c, vu.data(), nu, vk.data(), nk, dk.data(), du.data()));
            out.array(du.data(), nu);
            break;
          }
          case opSetInputDerivatives: case opGetOutputDerivatives: {
            const auto n = in.pod<std::uint64_t>();
            const auto vr = in.array<fmi2ValueReference>(n);
            const auto order = in.array<std::int32_t>(n);
            if (op == opSetInputDerivatives) {
              status(a.setRealInputDerivatives(c, vr.data(), n, order.data(), in.array<double>(n).data()));
            } else {
              std::vector<double> v(n);
              status(a.getRealOutputDerivatives(c, vr.data(), n, order.data(), v.data()));
              out.array(v.data(), n);
            }
            break;
          }
          case opDoStep: {
            const auto t = in.pod<double>(), h = in.pod<double>();
            const auto no_set_prior = in.pod<std::int32_t>();
            status(a.doStep(c, t, h, no_set_prior));
            break;
          }
          case opGetStatus: case opGetIntegerStatus: case opGetBooleanStatus: {
            const auto kind = static_cast<fmi2StatusKind>(in.pod<std::int32_t>());
            std::int32_t v = 0;
            if (op == opGetStatus) {
              fmi2Status s = fmi2OK;
              status(a.getStatus(c, kind, &s));
              v = s;
            } else {
              status((op == opGetIntegerStatus ? a.getIntegerStatus : a.getBooleanStatus)(c, kind, &v));
            }
            out.pod(v);
            break;
          }
          case opGetRealStatus: {
            double v = 0;
            status(a.getRealStatus(c, static_cast<fmi2StatusKind>(in.pod<std::int32_t>()), &v));
            out.pod(v);
            break;
          }
          case opGetStringStatus: {
            fmi2String v = nullptr;
            status(a.getStringStatus(c, static_cast<fmi2StatusKind>(in.pod<std::int32_t>()), &v));
            out.str(v);
            break;
          }
          default: ::_exit(4);
        }
      }
      std::fflush(stdout);  // what the FMU printed, before _exit could drop it
      if (!send_all(fd, out.frame())) ::_exit(3);
    } catch (...) {
      ::_exit(4);  // a malformed request (or an exception escaping the FMU): nothing sane to answer
    }
  }
}

// ---- the master's side ---------------------------------------------------------------------------

// The fmi2Component the master holds for a remote instance.
struct Remote {
  IsolatedLibrary* lib;
  std::uint64_t handle = 0;  // the child's fmi2Component
  std::string name;
  fmi2CallbackLogger logger = nullptr;
  fmi2ComponentEnvironment env = nullptr;
  double time = 0;           // simulated time: setupExperiment's start, then the end of each step
  std::vector<std::string> strings;  // what fmi2GetString last returned (valid until the next call)
  std::string status_string;
};

std::mutex g_mutex;
std::set<const Remote*> g_remotes;                      // live components (their pointers are never trusted blindly)
constexpr std::size_t kSlots = 64;                      // isolated libraries loaded at the same time
std::array<IsolatedLibrary*, kSlots> g_slots{};

Remote* remote_of(fmi2Component c) {
  std::lock_guard<std::mutex> lock(g_mutex);
  auto* r = static_cast<Remote*>(c);
  return g_remotes.count(r) ? r : nullptr;
}

}  // namespace

struct IsolatedLibrary::Impl {
  // The reply to one request, or nullopt when the child is gone (its death described in death_ and
  // logged through the component's logger).
  static std::optional<std::string> call(IsolatedLibrary& lib, Remote* r, std::uint8_t op, Writer& w,
                                         const std::string& when) {
    std::lock_guard<std::mutex> lock(lib.call_mutex_);
    if (!lib.alive_) {
      say(r, "the FMU's process is gone (" + lib.death_ + "); " + op_name(op) + " not called");
      return std::nullopt;
    }
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::milliseconds(static_cast<long long>(lib.call_timeout_s_ * 1000.0));
    const std::string what = std::string(op_name(op)) + when;
    if (!send_all(lib.fd_, w.frame())) return died(lib, r, what, false);
    std::string frame;
    for (;;) {
      bool timed_out = false;
      bool got = false;
      try {
        got = recv_frame(lib.fd_, *lib.rx_, frame, &deadline, &timed_out);
      } catch (const ProtocolError& e) {
        ::kill(lib.pid_, SIGKILL);
        lib.death_ = "it sent a malformed message (" + std::string(e.what()) + ") and was killed";
        return died(lib, r, what, false);
      }
      if (!got) return died(lib, r, what, timed_out);
      try {
        Reader in{frame};
        const auto kind = in.pod<std::uint8_t>();
        if (kind == kReply) return frame;
        if (kind != kLog) throw ProtocolError("unexpected message kind");
        const auto env = in.pod<std::uint64_t>();
        const auto status = in.pod<std::int32_t>();
        auto inst = in.str(), cat = in.str(), msg = in.str();
        Remote* target = remote_of(as_ptr<void>(env));
        if (!target && r && as_u64(r) == env) target = r;  // logged during fmi2Instantiate
        if (target && target->logger)
          target->logger(target->env, inst.first ? inst.second.c_str() : target->name.c_str(),
                         static_cast<fmi2Status>(status), cat.second.c_str(), "%s", msg.second.c_str());
      } catch (const ProtocolError& e) {
        ::kill(lib.pid_, SIGKILL);
        lib.death_ = "it sent a malformed message (" + std::string(e.what()) + ") and was killed";
        return died(lib, r, what, false);
      }
    }
  }

  static std::optional<std::string> died(IsolatedLibrary& lib, Remote* r, const std::string& what, bool timed_out) {
    if (timed_out) ::kill(lib.pid_, SIGKILL);
    int st = 0;
    pid_t w;
    do w = ::waitpid(lib.pid_, &st, 0); while (w < 0 && errno == EINTR);
    lib.alive_ = false;
    ::close(lib.fd_);
    lib.fd_ = -1;
    if (timed_out)
      lib.death_ = what + " did not return within the per-call limit of " + text::general(lib.call_timeout_s_, 10) +
                   " s; the FMU's process was killed";
    else if (lib.death_.empty() && w > 0 && WIFSIGNALED(st))
      lib.death_ = "the FMU crashed in " + what + ": signal " + std::to_string(WTERMSIG(st)) + " (" +
                   strsignal(WTERMSIG(st)) + ")";
    else if (lib.death_.empty() && w > 0 && WIFEXITED(st))
      lib.death_ = "the FMU's process exited with status " + std::to_string(WEXITSTATUS(st)) + " in " + what +
                   " (an FMU must return, not exit)";
    else if (lib.death_.empty())
      lib.death_ = "the FMU's process ended in " + what;
    else
      lib.death_ += " (in " + what + ")";
    say(r, lib.death_);
    return std::nullopt;
  }

  // A message for the component's log: the master's Instance keeps it and quotes it in its error.
  static void say(Remote* r, const std::string& msg) {
    if (r && r->logger) r->logger(r->env, r->name.c_str(), fmi2Fatal, "isolation", "%s", msg.c_str());
  }

  static std::string at(const Remote* r) { return r ? " (simulated time " + text::general(r->time, 10) + " s)" : ""; }

  static Writer request(std::uint8_t op, const Remote* r) {
    Writer w;
    w.pod(kRequest).pod(op);
    if (r) w.pod(r->handle);
    return w;
  }

  // The common shape: arguments written by `args`, the reply's outputs read by `outputs`.
  template <class Args, class Outputs>
  static fmi2Status run(fmi2Component c, std::uint8_t op, Args args, Outputs outputs, std::string when = {}) {
    Remote* r = remote_of(c);
    if (!r) return fmi2Error;  // not a component of ours (or freed): refused without touching it
    Writer w = request(op, r);
    args(w);
    auto reply = call(*r->lib, r, op, w, when.empty() ? at(r) : when);
    if (!reply) return fmi2Fatal;
    try {
      Reader in{*reply};
      in.pod<std::uint8_t>();
      const auto s = static_cast<fmi2Status>(in.pod<std::int32_t>());
      if (s < fmi2OK || s > fmi2Pending) throw ProtocolError("unknown status");
      outputs(in, s);
      return s;
    } catch (const ProtocolError& e) {
      IsolatedLibrary& lib = *r->lib;
      ::kill(lib.pid_, SIGKILL);
      lib.death_ = std::string("its answer to ") + op_name(op) + " was malformed (" + e.what() + "); it was killed";
      died(lib, r, op_name(op), false);
      return fmi2Fatal;
    }
  }
  static const char* version(const IsolatedLibrary& lib) { return lib.version_.c_str(); }
  static const char* types_platform(const IsolatedLibrary& lib) { return lib.types_platform_.c_str(); }
  static void none(Writer&) {}
  static void no_outputs(Reader&, fmi2Status) {}

  static fmi2Component instantiate(IsolatedLibrary& lib, fmi2String name, fmi2Type type, fmi2String guid,
                                   fmi2String uri, const fmi2CallbackFunctions* cb, fmi2Boolean visible,
                                   fmi2Boolean logging) {
    auto r = std::make_unique<Remote>();
    r->lib = &lib;
    r->name = name ? name : "";
    if (cb) { r->logger = cb->logger; r->env = cb->componentEnvironment; }
    Writer w = request(opInstantiate, nullptr);
    w.pod(as_u64(r.get())).str(name).str(guid).str(uri);
    w.pod(static_cast<std::int32_t>(type)).pod(static_cast<std::int32_t>(visible)).pod(static_cast<std::int32_t>(logging));
    auto reply = call(lib, r.get(), opInstantiate, w, "");
    if (!reply) return nullptr;
    try {
      Reader in{*reply};
      in.pod<std::uint8_t>();
      r->handle = in.pod<std::uint64_t>();
    } catch (const ProtocolError&) {
      return nullptr;
    }
    if (r->handle == 0) return nullptr;
    std::lock_guard<std::mutex> lock(g_mutex);
    g_remotes.insert(r.get());
    return r.release();
  }

  static void free_instance(fmi2Component c) {
    Remote* r = remote_of(c);
    if (!r) return;
    if (r->lib->alive_) {
      Writer w = request(opFreeInstance, r);
      call(*r->lib, r, opFreeInstance, w, at(r));
    }
    std::lock_guard<std::mutex> lock(g_mutex);
    g_remotes.erase(r);
    delete r;
  }
};

namespace {

using I = IsolatedLibrary::Impl;

fmi2Status p_set_debug_logging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
  return I::run(c, opSetDebugLogging, [&](Writer& w) {
    w.pod(static_cast<std::int32_t>(on)).pod(static_cast<std::uint64_t>(cats ? n : 0));
    for (std::size_t k = 0; cats && k < n; ++k) w.str(cats[k]);
  }, I::no_outputs);
}
fmi2Status p_setup_experiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                              fmi2Boolean stop_defined, fmi2Real stop) {
  if (Remote* r = remote_of(c)) r->time = start;
  return I::run(c, opSetupExperiment, [&](Writer& w) {
    w.pod(static_cast<std::int32_t>(tol_defined)).pod(tol).pod(start).pod(static_cast<std::int32_t>(stop_defined)).pod(stop);
  }, I::no_outputs);
}
template <std::uint8_t Op>
fmi2Status p_simple(fmi2Component c) { return I::run(c, Op, I::none, I::no_outputs); }

template <std::uint8_t Op, class T>
fmi2Status p_get(fmi2Component c, const fmi2ValueReference vr[], size_t n, T out[]) {
  if (n > 0 && (!vr || !out)) return fmi2Error;
  return I::run(c, Op, [&](Writer& w) { w.pod(static_cast<std::uint64_t>(n)).array(vr, n); },
                [&](Reader& in, fmi2Status) {
                  auto v = in.array<T>(n);
                  std::copy(v.begin(), v.end(), out);
                });
}
template <std::uint8_t Op, class T>
fmi2Status p_set(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T in[]) {
  if (n > 0 && (!vr || !in)) return fmi2Error;
  return I::run(c, Op, [&](Writer& w) { w.pod(static_cast<std::uint64_t>(n)).array(vr, n).array(in, n); },
                I::no_outputs);
}
fmi2Status p_get_string(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String out[]) {
  if (n > 0 && (!vr || !out)) return fmi2Error;
  Remote* r = remote_of(c);
  return I::run(c, opGetString, [&](Writer& w) { w.pod(static_cast<std::uint64_t>(n)).array(vr, n); },
                [&](Reader& in, fmi2Status) {
                  std::vector<std::pair<bool, std::string>> got;
                  for (std::size_t k = 0; k < n; ++k) got.push_back(in.str());
                  r->strings.clear();
                  for (auto& g : got) r->strings.push_back(std::move(g.second));
                  for (std::size_t k = 0; k < n; ++k) out[k] = got[k].first ? r->strings[k].c_str() : nullptr;
                });
}
fmi2Status p_set_string(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String in[]) {
  if (n > 0 && (!vr || !in)) return fmi2Error;
  return I::run(c, opSetString, [&](Writer& w) {
    w.pod(static_cast<std::uint64_t>(n)).array(vr, n);
    for (std::size_t k = 0; k < n; ++k) w.str(in[k]);
  }, I::no_outputs);
}
fmi2Status p_get_state(fmi2Component c, fmi2FMUstate* s) {
  if (!s) return fmi2Error;
  return I::run(c, opGetState, [&](Writer& w) { w.pod(as_u64(*s)); },
                [&](Reader& in, fmi2Status) { *s = as_ptr<void>(in.pod<std::uint64_t>()); });
}
fmi2Status p_set_state(fmi2Component c, fmi2FMUstate s) {
  return I::run(c, opSetState, [&](Writer& w) { w.pod(as_u64(s)); }, I::no_outputs);
}
fmi2Status p_free_state(fmi2Component c, fmi2FMUstate* s) {
  if (!s) return fmi2Error;
  fmi2Status st = I::run(c, opFreeState, [&](Writer& w) { w.pod(as_u64(*s)); }, I::no_outputs);
  *s = nullptr;
  return st;
}
fmi2Status p_state_size(fmi2Component c, fmi2FMUstate s, size_t* size) {
  if (!size) return fmi2Error;
  return I::run(c, opStateSize, [&](Writer& w) { w.pod(as_u64(s)); },
                [&](Reader& in, fmi2Status) { *size = static_cast<std::size_t>(in.pod<std::uint64_t>()); });
}
fmi2Status p_serialize(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
  if (size > 0 && !bytes) return fmi2Error;
  return I::run(c, opSerialize, [&](Writer& w) { w.pod(as_u64(s)).pod(static_cast<std::uint64_t>(size)); },
                [&](Reader& in, fmi2Status) {
                  const std::string got = in.bytes();
                  if (got.size() != size) throw ProtocolError("serialized state of the wrong size");
                  if (size) std::memcpy(bytes, got.data(), size);
                });
}
fmi2Status p_deserialize(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* s) {
  if (!s || (size > 0 && !bytes)) return fmi2Error;
  return I::run(c, opDeserialize, [&](Writer& w) { w.bytes(bytes, size); },
                [&](Reader& in, fmi2Status) { *s = as_ptr<void>(in.pod<std::uint64_t>()); });
}
fmi2Status p_directional(fmi2Component c, const fmi2ValueReference vu[], size_t nu, const fmi2ValueReference vk[],
                         size_t nk, const fmi2Real dk[], fmi2Real du[]) {
  if ((nu > 0 && (!vu || !du)) || (nk > 0 && (!vk || !dk))) return fmi2Error;
  return I::run(c, opDirectionalDerivative, [&](Writer& w) {
    w.pod(static_cast<std::uint64_t>(nu)).pod(static_cast<std::uint64_t>(nk)).array(vu, nu).array(vk, nk).array(dk, nk);
  }, [&](Reader& in, fmi2Status) {
    auto v = in.array<double>(nu);
    std::copy(v.begin(), v.end(), du);
  });
}
fmi2Status p_set_input_derivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                   const fmi2Real value[]) {
  if (n > 0 && (!vr || !order || !value)) return fmi2Error;
  return I::run(c, opSetInputDerivatives,
                [&](Writer& w) { w.pod(static_cast<std::uint64_t>(n)).array(vr, n).array(order, n).array(value, n); },
                I::no_outputs);
}
fmi2Status p_get_output_derivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                    const fmi2Integer order[], fmi2Real value[]) {
  if (n > 0 && (!vr || !order || !value)) return fmi2Error;
  return I::run(c, opGetOutputDerivatives,
                [&](Writer& w) { w.pod(static_cast<std::uint64_t>(n)).array(vr, n).array(order, n); },
                [&](Reader& in, fmi2Status) {
                  auto v = in.array<double>(n);
                  std::copy(v.begin(), v.end(), value);
                });
}
fmi2Status p_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
  fmi2Status s = I::run(c, opDoStep,
                        [&](Writer& w) { w.pod(t).pod(h).pod(static_cast<std::int32_t>(no_set_prior)); },
                        I::no_outputs, " at t = " + text::general(t, 10) + " s (step " + text::general(h, 10) + " s)");
  if (s == fmi2OK || s == fmi2Warning)
    if (Remote* r = remote_of(c)) r->time = t + h;
  return s;
}
template <std::uint8_t Op, class T>
fmi2Status p_status(fmi2Component c, const fmi2StatusKind kind, T* value) {
  if (!value) return fmi2Error;
  return I::run(c, Op, [&](Writer& w) { w.pod(static_cast<std::int32_t>(kind)); },
                [&](Reader& in, fmi2Status) {
                  if constexpr (std::is_same_v<T, fmi2Real>) *value = in.pod<double>();
                  else *value = static_cast<T>(in.pod<std::int32_t>());
                });
}
fmi2Status p_string_status(fmi2Component c, const fmi2StatusKind kind, fmi2String* value) {
  if (!value) return fmi2Error;
  Remote* r = remote_of(c);
  return I::run(c, opGetStringStatus, [&](Writer& w) { w.pod(static_cast<std::int32_t>(kind)); },
                [&](Reader& in, fmi2Status) {
                  auto s = in.str();
                  r->status_string = s.second;
                  *value = s.first ? r->status_string.c_str() : nullptr;
                });
}

// fmi2GetVersion, fmi2GetTypesPlatform and fmi2Instantiate take no component: one set of functions
// per slot tells the libraries apart.
template <std::size_t S>
const char* slot_version() { return g_slots[S] ? I::version(*g_slots[S]) : ""; }
template <std::size_t S>
const char* slot_types_platform() { return g_slots[S] ? I::types_platform(*g_slots[S]) : ""; }
template <std::size_t S>
fmi2Component slot_instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String uri,
                               const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
  return g_slots[S] ? I::instantiate(*g_slots[S], name, type, guid, uri, cb, visible, logging) : nullptr;
}

struct SlotFunctions {
  fmi2GetVersionTYPE* version;
  fmi2GetTypesPlatformTYPE* types_platform;
  fmi2InstantiateTYPE* instantiate;
};
template <std::size_t... S>
constexpr std::array<SlotFunctions, sizeof...(S)> make_slot_table(std::index_sequence<S...>) {
  return {SlotFunctions{&slot_version<S>, &slot_types_platform<S>, &slot_instantiate<S>}...};
}
constexpr auto kSlotTable = make_slot_table(std::make_index_sequence<kSlots>());

}  // namespace

IsolatedLibrary::IsolatedLibrary(const std::filesystem::path& so, std::string label, double call_timeout_seconds)
    : label_(std::move(label)), call_timeout_s_(call_timeout_seconds > 0 ? call_timeout_seconds : 1e9) {
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    std::size_t s = 0;
    while (s < kSlots && g_slots[s]) ++s;
    if (s == kSlots)
      throw ImportError(label_ + ": more than " + std::to_string(kSlots) + " isolated FMUs loaded at the same time");
    g_slots[s] = this;
    slot_ = s;
  }
  auto release_slot = [this] {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_slots[slot_] = nullptr;
  };
  int fds[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0) {
    release_slot();
    throw ImportError(label_ + ": cannot create the socket pair for the FMU's process: " + std::strerror(errno));
  }
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t parent = ::getpid();
  pid_ = ::fork();
  if (pid_ < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    release_slot();
    throw ImportError(label_ + ": cannot start the FMU's process: " + std::strerror(errno));
  }
  if (pid_ == 0) {
    // The child: dies with the master; keeps stdin/out/err and its socket only, so that no other
    // FMU's socket stays open here (its EOF is how the master notices that FMU's death).
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(5);
    ::signal(SIGPIPE, SIG_IGN);
    // The FMU's crash must end this process by its signal, which the master reports: handlers the
    // master installed (a sanitizer's, an application's) are not the FMU's.
    for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) ::signal(sig, SIG_DFL);
    ::signal(SIGINT, SIG_IGN);  // Ctrl-C is the master's to handle; it ends the child by closing the socket
    const int fd = 3;
    if (fds[1] != fd) {
      ::dup2(fds[1], fd);
    } else {
      ::fcntl(fd, F_SETFD, 0);
    }
    ::close_range(fd + 1, ~0U, 0);
    serve(fd, so);
  }
  ::close(fds[1]);
  fd_ = fds[0];
  alive_ = true;
  rx_ = std::make_shared<RxBuffer>();
  {  // a blocked recv wakes at least once a second to compare with the call's deadline
    const double wake_s = std::min(call_timeout_s_, 1.0);
    timeval tv{static_cast<time_t>(wake_s), static_cast<suseconds_t>((wake_s - std::floor(wake_s)) * 1e6)};
    if (tv.tv_sec == 0 && tv.tv_usec == 0) tv.tv_usec = 1000;
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  // The child's first word: loaded (with version and platform) or why not.
  std::string frame;
  bool timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::milliseconds(static_cast<long long>(std::min(call_timeout_s_, 1e6) * 1000.0));
  std::string failure;
  try {
    if (recv_frame(fd_, *rx_, frame, &deadline, &timed_out)) {
      Reader in{frame};
      const auto kind = in.pod<std::uint8_t>();
      if (kind == kReady) {
        version_ = in.str().second;
        types_platform_ = in.str().second;
      } else if (kind == kLoadFailed) {
        failure = in.str().second;
      } else {
        failure = label_ + ": the FMU's process sent a malformed first message";
      }
    } else {
      Impl::died(*this, nullptr, "dlopen (library constructors)", timed_out);
      failure = label_ + ": loading " + so.filename().string() + " in its own process failed: " + death_;
    }
  } catch (const ProtocolError& e) {
    failure = label_ + ": the FMU's process sent a malformed first message (" + e.what() + ")";
  }
  if (!failure.empty()) {
    if (alive_) {
      ::kill(pid_, SIGKILL);
      Impl::died(*this, nullptr, "dlopen", false);
    }
    release_slot();
    throw ImportError(failure);
  }
  api_.getVersion = kSlotTable[slot_].version;
  api_.getTypesPlatform = kSlotTable[slot_].types_platform;
  api_.instantiate = kSlotTable[slot_].instantiate;
  api_.freeInstance = &Impl::free_instance;
  api_.setDebugLogging = &p_set_debug_logging;
  api_.setupExperiment = &p_setup_experiment;
  api_.enterInitializationMode = &p_simple<opEnterInit>;
  api_.exitInitializationMode = &p_simple<opExitInit>;
  api_.terminate = &p_simple<opTerminate>;
  api_.reset = &p_simple<opReset>;
  api_.cancelStep = &p_simple<opCancelStep>;
  api_.getReal = &p_get<opGetReal, fmi2Real>;
  api_.getInteger = &p_get<opGetInteger, fmi2Integer>;
  api_.getBoolean = &p_get<opGetBoolean, fmi2Boolean>;
  api_.getString = &p_get_string;
  api_.setReal = &p_set<opSetReal, fmi2Real>;
  api_.setInteger = &p_set<opSetInteger, fmi2Integer>;
  api_.setBoolean = &p_set<opSetBoolean, fmi2Boolean>;
  api_.setString = &p_set_string;
  api_.getFMUstate = &p_get_state;
  api_.setFMUstate = &p_set_state;
  api_.freeFMUstate = &p_free_state;
  api_.serializedFMUstateSize = &p_state_size;
  api_.serializeFMUstate = &p_serialize;
  api_.deSerializeFMUstate = &p_deserialize;
  api_.getDirectionalDerivative = &p_directional;
  api_.setRealInputDerivatives = &p_set_input_derivatives;
  api_.getRealOutputDerivatives = &p_get_output_derivatives;
  api_.doStep = &p_do_step;
  api_.getStatus = &p_status<opGetStatus, fmi2Status>;
  api_.getRealStatus = &p_status<opGetRealStatus, fmi2Real>;
  api_.getIntegerStatus = &p_status<opGetIntegerStatus, fmi2Integer>;
  api_.getBooleanStatus = &p_status<opGetBooleanStatus, fmi2Boolean>;
  api_.getStringStatus = &p_string_status;
}

IsolatedLibrary::~IsolatedLibrary() {
  if (alive_) {
    Writer w;
    w.pod(kRequest).pod(static_cast<std::uint8_t>(opQuit));
    send_all(fd_, w.frame());
    // The child _exits on opQuit at once; a second's grace, then it is killed.
    for (int i = 0; i < 100; ++i) {
      int st = 0;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) { alive_ = false; break; }
      ::usleep(10000);
    }
    if (alive_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
      alive_ = false;
    }
    ::close(fd_);
  }
  std::lock_guard<std::mutex> lock(g_mutex);
  g_slots[slot_] = nullptr;
  // Components never freed (after fmi2Fatal no call is allowed, fmi2FreeInstance included).
  for (auto it = g_remotes.begin(); it != g_remotes.end();)
    if ((*it)->lib == this) {
      delete *it;
      it = g_remotes.erase(it);
    } else {
      ++it;
    }
}

}  // namespace dieselmpc::master
