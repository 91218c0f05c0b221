// A load run in a child process (see detail.h: loadInChildProcess). The child writes what it
// loaded, or the LoadError it threw, into an anonymous memory file (memfd) in one small binary
// layout; the parent waits for it, checks every length against the file's size and rebuilds the
// LoadedVolume. Nothing the child did survives but that file: a library that aborts, overruns a
// buffer or hangs takes down only the child.
#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/core.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "renderer/core/io/detail.h"

namespace fs = std::filesystem;

namespace lensroom::io {

namespace {
// Layout (native byte order: the file never leaves the machine or outlives the load):
//   u32 magic, u32 kind (0 volume, 1 LoadError, 2 BudgetError)
//   kind 0: u64 peakBytes, strings seriesUid, notes, series, study (9 strings in StudyInfo's
//           order); u64 frame count; per frame
//           i32 dims[3], f64 worldFromVoxel[16], i32 storedType, f32 min, f32 max, f32 samples
//   kind 1, 2: u64 needed, u64 budget, string message
// A string is u64 length + bytes; a string list is u64 count + strings.
constexpr std::uint32_t kMagic = 0x4c525643;  // "LRVC"
// A child that runs longer than this is stopped (SIGALRM) and the load refused.
constexpr unsigned kChildSeconds = 600;

class Writer {
 public:
  explicit Writer(int fd) : fd_(fd) {}
  bool ok() const { return ok_; }
  void bytes(const void* p, std::size_t n) {
    const char* c = static_cast<const char*>(p);
    while (ok_ && n > 0) {
      const ssize_t w = ::write(fd_, c, n);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        ok_ = false;
        return;
      }
      c += w;
      n -= static_cast<std::size_t>(w);
    }
  }
  template <typename T>
  void pod(const T& v) {
    bytes(&v, sizeof v);
  }
  void str(const std::string& s) {
    pod<std::uint64_t>(s.size());
    bytes(s.data(), s.size());
  }
  void strs(const std::vector<std::string>& v) {
    pod<std::uint64_t>(v.size());
    for (const std::string& s : v) str(s);
  }

 private:
  int fd_;
  bool ok_ = true;
};

class Reader {
 public:
  Reader(const unsigned char* p, std::size_t n, const fs::path& path) : p_(p), n_(n), path_(path) {}
  void bytes(void* dst, std::size_t n) {
    if (n > n_ - at_) fail(path_, "the isolated reader handed back a truncated result");
    std::memcpy(dst, p_ + at_, n);
    at_ += n;
  }
  template <typename T>
  T pod() {
    T v;
    bytes(&v, sizeof v);
    return v;
  }
  // A count of items of at least `itemBytes` each that must fit in what is left.
  std::uint64_t count(std::size_t itemBytes) {
    const auto c = pod<std::uint64_t>();
    if (itemBytes > 0 && c > (n_ - at_) / itemBytes)
      fail(path_, "the isolated reader handed back a corrupt result");
    return c;
  }
  std::string str() {
    std::string s(count(1), '\0');
    bytes(s.data(), s.size());
    return s;
  }
  std::vector<std::string> strs() {
    std::vector<std::string> v(count(sizeof(std::uint64_t)));
    for (std::string& s : v) s = str();
    return v;
  }
  bool done() const { return at_ == n_; }

 private:
  const unsigned char* p_;
  std::size_t n_, at_ = 0;
  const fs::path& path_;
};

// StudyInfo's strings in one fixed order, for writing and reading alike.
template <typename Study>
auto studyFields(Study& s) {
  return std::array{&s.modality,         &s.patientName,       &s.patientId,
                    &s.studyDate,        &s.studyDescription,  &s.seriesDescription,
                    &s.studyInstanceUid, &s.seriesInstanceUid, &s.frameOfReferenceUid};
}

void writeVolume(Writer& w, const LoadedVolume& out) {
  w.pod(kMagic);
  w.pod<std::uint32_t>(0);
  w.pod<std::uint64_t>(out.peakBytes);
  w.str(out.seriesUid);
  w.strs(out.notes);
  w.strs(out.series);
  for (const std::string* s : studyFields(out.study)) w.str(*s);
  w.pod<std::uint64_t>(out.frames.size());
  for (const Volume& v : out.frames) {
    w.bytes(&v.dims, sizeof v.dims);
    w.bytes(&v.worldFromVoxel, sizeof v.worldFromVoxel);
    w.pod(static_cast<std::int32_t>(v.storedType));
    w.pod(v.minValue);
    w.pod(v.maxValue);
    w.pod<std::uint64_t>(v.voxels.size());
    w.bytes(v.voxels.data(), v.voxels.size() * sizeof(float));
  }
}

void writeError(Writer& w, std::uint32_t kind, std::uint64_t needed, std::uint64_t budget,
                const std::string& what) {
  w.pod(kMagic);
  w.pod(kind);
  w.pod(needed);
  w.pod(budget);
  w.str(what);
}

LoadedVolume readResult(const unsigned char* p, std::size_t n, const fs::path& path) {
  Reader r(p, n, path);
  if (r.pod<std::uint32_t>() != kMagic)
    fail(path, "the isolated reader handed back a corrupt result");
  const auto kind = r.pod<std::uint32_t>();
  if (kind == 1 || kind == 2) {
    const auto needed = r.pod<std::uint64_t>();
    const auto budget = r.pod<std::uint64_t>();
    const std::string what = r.str();
    if (kind == 2) throw BudgetError(what, needed, budget);
    throw LoadError(what);
  }
  if (kind != 0) fail(path, "the isolated reader handed back a corrupt result");
  LoadedVolume out;
  out.peakBytes = r.pod<std::uint64_t>();
  out.seriesUid = r.str();
  out.notes = r.strs();
  out.series = r.strs();
  for (std::string* s : studyFields(out.study)) *s = r.str();
  const std::size_t frameBytes = sizeof(glm::ivec3) + sizeof(glm::dmat4) + 4 + 8 + 8;
  out.frames.resize(r.count(frameBytes));
  for (Volume& v : out.frames) {
    r.bytes(&v.dims, sizeof v.dims);
    r.bytes(&v.worldFromVoxel, sizeof v.worldFromVoxel);
    const auto type = r.pod<std::int32_t>();
    if (type < 0 || type > static_cast<std::int32_t>(VoxelType::Float64))
      fail(path, "the isolated reader handed back a corrupt result");
    v.storedType = static_cast<VoxelType>(type);
    v.minValue = r.pod<float>();
    v.maxValue = r.pod<float>();
    v.voxels.resize(r.count(sizeof(float)));
    if (v.dims.x <= 0 || v.dims.y <= 0 || v.dims.z <= 0 || v.voxelCount() != v.voxels.size())
      fail(path, "the isolated reader handed back a corrupt result");
    r.bytes(v.voxels.data(), v.voxels.size() * sizeof(float));
  }
  if (!r.done()) fail(path, "the isolated reader handed back a corrupt result");
  return out;
}

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define LENSROOM_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define LENSROOM_SANITIZED 1
#endif

// A library that allocates what a corrupt length claims (GDCM sizes a value to its element's
// length before reading it: 3.5 GB for a few-KB file, found by the dicom fuzz target) must fail
// that allocation, not take the machine's memory: the child may hold what the parent holds now
// plus the load's budget and 512 MiB for the library's own use. (Not under the sanitizers, whose
// shadow memory counts against the same limit.)
void limitChildMemory(std::size_t budgetBytes) {
#ifndef LENSROOM_SANITIZED
  std::ifstream statm("/proc/self/statm");
  std::size_t size = 0, resident = 0, shared = 0, text = 0, lib = 0, dataPages = 0;
  if (!(statm >> size >> resident >> shared >> text >> lib >> dataPages)) return;
  const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  const std::size_t limit =
      dataPages * page + std::min(budgetBytes, std::size_t{1} << 40) + (std::size_t{512} << 20);
  const rlimit r{limit, limit};
  ::setrlimit(RLIMIT_DATA, &r);
#else
  (void)budgetBytes;
#endif
}

// The child: run the load, write its result, leave without running the parent's exit handlers.
[[noreturn]] void runChild(int fd, std::size_t budgetBytes,
                           const std::function<LoadedVolume()>& load) {
  ::alarm(kChildSeconds);
  limitChildMemory(budgetBytes);
  Writer w(fd);
  try {
    const LoadedVolume out = load();
    writeVolume(w, out);
  } catch (const BudgetError& e) {
    writeError(w, 2, e.needed, e.budget, e.what());
  } catch (const LoadError& e) {
    writeError(w, 1, 0, 0, e.what());
  } catch (const std::bad_alloc&) {
    writeError(
        w, 1, 0, 0,
        "out of memory: the file claims more than the memory budget allows (corrupt lengths?)");
  } catch (const std::exception& e) {
    writeError(w, 1, 0, 0, e.what());
  } catch (...) {
    writeError(w, 1, 0, 0, "unknown error");
  }
  ::_exit(w.ok() ? 0 : 3);
}

// What a child's load reports (reportProgress), in a page shared with the parent, which reads it
// while it waits. Set in the child only.
struct ProgressPage {
  std::atomic<std::uint64_t> done{0}, total{0};
  std::array<char, 64> what{};
};
ProgressPage* g_childProgress = nullptr;

std::string signalName(int sig) {
  const char* d = ::sigdescr_np(sig);
  return fmt::format("signal {} ({})", sig, d ? d : "unknown");
}
}  // namespace

std::string progressLine(const char* what, std::uint64_t done, std::uint64_t total) {
  if (total == 0) return fmt::format("{}: {}", what, done);
  return fmt::format("{}: {} of {} ({} %)", what, done, total, done * 100 / total);
}

void reportProgress(const std::function<void(const std::string&)>& progress, const char* what,
                    std::uint64_t done, std::uint64_t total) {
  if (g_childProgress) {
    ProgressPage& p = *g_childProgress;
    std::strncpy(p.what.data(), what, p.what.size() - 1);
    p.done.store(done);
    p.total.store(total);
    return;
  }
  if (!progress) return;
  thread_local std::chrono::steady_clock::time_point last{};
  const auto now = std::chrono::steady_clock::now();
  const bool lastUnit = total > 0 && done >= total;
  if (!lastUnit && now - last < std::chrono::seconds(1)) return;
  last = now;
  progress(progressLine(what, done, total));
}

LoadedVolume loadInChildProcess(const fs::path& path, const char* reader, std::size_t budgetBytes,
                                const std::function<LoadedVolume()>& load,
                                const std::function<void(const std::string&)>& progress) {
  // The child's progress page (reportProgress), shared across the fork.
  void* shared = ::mmap(nullptr, sizeof(ProgressPage), PROT_READ | PROT_WRITE,
                        MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (shared == MAP_FAILED)
    fail(path, fmt::format("cannot isolate the {}: mmap: {}", reader, std::strerror(errno)));
  ProgressPage* page = new (shared) ProgressPage();
  struct PageUnmapper {
    void* p;
    bool done = false;
    ~PageUnmapper() {
      if (!done) ::munmap(p, sizeof(ProgressPage));
    }
  } pageGuard{shared};
  const int fd = ::memfd_create("lensroom-load", MFD_CLOEXEC);
  if (fd < 0)
    fail(path,
         fmt::format("cannot isolate the {}: memfd_create: {}", reader, std::strerror(errno)));
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int e = errno;
    ::close(fd);
    fail(path, fmt::format("cannot isolate the {}: fork: {}", reader, std::strerror(e)));
  }
  if (pid == 0) {
    g_childProgress = page;
    runChild(fd, budgetBytes, load);
  }

  // Without a listener the parent just waits; with one it looks at the child's page every 50 ms
  // and passes it on about once a second.
  int status = 0;
  pid_t got;
  auto lastReport = std::chrono::steady_clock::now();
  std::uint64_t reportedDone = 0;
  while (true) {
    got = ::waitpid(pid, &status, progress ? WNOHANG : 0);
    if (got < 0 && errno == EINTR) continue;
    if (got != 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = std::chrono::steady_clock::now();
    const std::uint64_t done = page->done.load(), total = page->total.load();
    if (total > 0 && done != reportedDone && now - lastReport >= std::chrono::seconds(1)) {
      lastReport = now;
      reportedDone = done;
      std::array<char, 64> what = page->what;
      what.back() = '\0';
      progress(progressLine(what.data(), done, total));
    }
  }
  // The child's last word, however quick it was: "decoding DICOM files: 512 of 512 (100 %)".
  if (progress && page->total.load() > 0 && page->done.load() != reportedDone) {
    std::array<char, 64> what = page->what;
    what.back() = '\0';
    progress(progressLine(what.data(), page->done.load(), page->total.load()));
  }
  pageGuard.done = true;
  ::munmap(page, sizeof(ProgressPage));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (got < 0)
    fail(path, fmt::format("the {} could not be waited for: {}", reader, std::strerror(errno)));
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGALRM)
      fail(path, fmt::format("the {} ran past {} s and was stopped; nothing was loaded", reader,
                             kChildSeconds));
    fail(path, fmt::format("the {} stopped on {} reading this input (a malformed file the decoding "
                           "library does not handle); nothing was loaded",
                           reader, signalName(sig)));
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    fail(path,
         fmt::format(
             "the {} exited with status {} before handing back its result; nothing was loaded",
             reader, WIFEXITED(status) ? WEXITSTATUS(status) : -1));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || st.st_size <= 0)
    fail(path, fmt::format("the {} handed back no result", reader));
  const auto size = static_cast<std::size_t>(st.st_size);
  void* map = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  if (map == MAP_FAILED)
    fail(path, fmt::format("cannot read the {}'s result: {}", reader, std::strerror(errno)));
  struct Unmapper {
    void* p;
    std::size_t n;
    ~Unmapper() { ::munmap(p, n); }
  } unmapper{map, size};
  return readResult(static_cast<const unsigned char*>(map), size, path);
}

}  // namespace lensroom::io
