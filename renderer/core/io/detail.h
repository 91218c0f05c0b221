#pragma once
// Shared by the format readers in renderer/core/io: error messages that name the file, the memory
// budget and file-length checks made before any sample is allocated, and the one typed conversion
// loop (a switch per file, never a call per voxel).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

#include "renderer/core/io/load.h"

namespace lensroom::io {

// Throws LoadError("<path>: <what>").
[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what);

// Size of a regular file, or fail() naming why it cannot be read.
std::uintmax_t fileSizeOrFail(const std::filesystem::path& path);

// dims must be >= 1 and their product times frames must fit the budget as float samples plus
// rawBytesPerSample more per sample (a raw copy of the file's samples held while converting).
// Returns the bytes checked (the load's peak); throws BudgetError when over.
std::size_t checkGrid(const std::filesystem::path& path, std::int64_t nx, std::int64_t ny,
                      std::int64_t nz, std::int64_t frames, const LoadOptions& options,
                      std::size_t rawBytesPerSample = 0);

// Every entry finite, the 3x3 part invertible (|det| well above rounding) and the last row 0 0 0 1.
void checkWorldFromVoxel(const std::filesystem::path& path, const glm::dmat4& worldFromVoxel,
                         const char* where);

// Converts n samples of the given stored type to float, applying value * slope + inter when
// scaled is true. `src` may be unaligned.
void convertSamples(VoxelType type, const void* src, std::size_t n, float* dst, bool scaled,
                    double slope, double inter);
std::size_t bytesPerSample(VoxelType type);

// Runs `load` in a forked child process and returns what it loaded, or throws the LoadError
// (BudgetError) it threw. A child that dies on a signal (a library's assertion, a memory error),
// exits without a result or runs past 10 minutes becomes a LoadError naming `reader` and the
// signal. For libraries that may abort, overrun or leak on malformed input (GDCM as Debian builds
// it, teem): the server that reads a hostile file keeps running, and keeps nothing of the
// library's. The result is copied back through a memfd, so the load briefly holds its samples
// twice. The child may allocate what the process holds plus `budgetBytes` plus 512 MiB
// (RLIMIT_DATA; not under the sanitizers): a corrupt length that a library allocates fails as a
// LoadError.
// `progress` (LoadOptions::progress) hears, about once a second, what the child reported with
// reportProgress().
LoadedVolume loadInChildProcess(const std::filesystem::path& path, const char* reader,
                                std::size_t budgetBytes, const std::function<LoadedVolume()>& load,
                                const std::function<void(const std::string&)>& progress = {});

// A long step's progress: `done` of `total` units of `what` ("decoding DICOM files"). In a child
// of loadInChildProcess it goes to the page the parent reads; otherwise to `progress` directly,
// at most about once a second (and always for the last unit of a known total).
void reportProgress(const std::function<void(const std::string&)>& progress, const char* what,
                    std::uint64_t done, std::uint64_t total);
// "what: done of total (P %)", the line both report.
std::string progressLine(const char* what, std::uint64_t done, std::uint64_t total);

LoadedVolume loadNifti(const std::filesystem::path& path, const LoadOptions& options);
// DICOM, read in a child process (loadInChildProcess) by loadDicomInProcess.
LoadedVolume loadDicom(const std::filesystem::path& path, const LoadOptions& options);
LoadedVolume loadDicomInProcess(const std::filesystem::path& path, const LoadOptions& options);
// NRRD, read in a child process (loadInChildProcess) by loadNrrdInProcess.
LoadedVolume loadNrrd(const std::filesystem::path& path, const LoadOptions& options);
LoadedVolume loadNrrdInProcess(const std::filesystem::path& path, const LoadOptions& options);
LoadedVolume loadStack(const std::filesystem::path& path, const LoadOptions& options);
LoadedVolume loadInv3(const std::filesystem::path& path, const LoadOptions& options);

}  // namespace lensroom::io
