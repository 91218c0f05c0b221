// InVesalius projects written here with libarchive's writer (ustar, then gzip or another filter,
// as InVesalius' Python tarfile writes them), so that the loader is checked against real archives.
// A lying tar header is made by patching the size field of a real ustar header (and its checksum).
#include <gtest/gtest.h>

#include <archive.h>
#include <archive_entry.h>
#include <sys/resource.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "renderer/core/io/load.h"
#include "tests/core/io_test_writers.h"
#include "tests/core/io_util.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {

struct Entry {
  std::string name;
  std::string data;
  std::uint64_t claimedSize = 0;  // 0: the data's own size
};

std::string plist(const std::string& dtype, int nz, int ny, int nx) {
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<plist version=\"1.0\">\n<dict>\n"
         "\t<key>matrix</key>\n\t<dict>\n\t\t<key>dtype</key>\n\t\t<string>" +
         dtype +
         "</string>\n\t\t<key>filename</key>\n\t\t<string>matrix.dat</string>\n"
         "\t\t<key>shape</key>\n\t\t<array>\n\t\t\t<integer>" +
         std::to_string(nz) + "</integer>\n\t\t\t<integer>" + std::to_string(ny) +
         "</integer>\n\t\t\t<integer>" + std::to_string(nx) +
         "</integer>\n\t\t</array>\n\t</dict>\n"
         "\t<key>modality</key>\n\t<string>CT</string>\n"
         "\t<key>spacing</key>\n\t<array>\n\t\t<real>1.0</real>\n\t\t<real>1.0</real>\n"
         "\t\t<real>2.0</real>\n\t</array>\n</dict>\n</plist>\n";
}

la_ssize_t appendTo(archive*, void* out, const void* buf, size_t n) {
  static_cast<std::string*>(out)->append(static_cast<const char*>(buf), n);
  return static_cast<la_ssize_t>(n);
}

// A plain ustar archive of the entries, with each claimed size patched into its header.
std::string ustar(const std::vector<Entry>& entries) {
  std::string out;
  archive* a = archive_write_new();
  archive_write_set_format_ustar(a);
  archive_write_add_filter_none(a);
  archive_write_set_bytes_in_last_block(a, 1);
  EXPECT_EQ(archive_write_open(a, &out, nullptr, appendTo, nullptr), ARCHIVE_OK);
  std::vector<std::size_t> headerAt;
  for (const Entry& e : entries) {
    headerAt.push_back(out.size());
    archive_entry* entry = archive_entry_new();
    archive_entry_set_pathname(entry, ("tmpabc/" + e.name).c_str());
    archive_entry_set_filetype(entry, AE_IFREG);
    archive_entry_set_perm(entry, 0644);
    archive_entry_set_size(entry, static_cast<la_int64_t>(e.data.size()));
    EXPECT_EQ(archive_write_header(a, entry), ARCHIVE_OK);
    archive_write_data(a, e.data.data(), e.data.size());
    archive_write_finish_entry(a);
    archive_entry_free(entry);
  }
  archive_write_close(a);
  archive_write_free(a);
  // Header offsets: every entry takes 512 bytes of header plus its data rounded up to 512.
  std::size_t at = 0;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const Entry& e = entries[i];
    if (e.claimedSize) {
      char field[24];
      std::snprintf(field, sizeof field, "%011llo", static_cast<unsigned long long>(e.claimedSize));
      std::memcpy(&out[at + 124], field, 12);  // 11 octal digits and a NUL
      std::memset(&out[at + 148], ' ', 8);
      unsigned sum = 0;
      for (std::size_t k = 0; k < 512; ++k) sum += static_cast<unsigned char>(out[at + k]);
      char chk[24];
      std::snprintf(chk, sizeof chk, "%06o", sum & 0777777u);
      std::memcpy(&out[at + 148], chk, 7);  // 6 octal digits and a NUL, then the space
    }
    at += 512 + (e.data.size() + 511) / 512 * 512;
  }
  return out;
}

// `tar` through one libarchive write filter (ARCHIVE_FILTER_GZIP, _XZ, _BZIP2).
void writeCompressed(const fs::path& file, const std::string& tar, int filter) {
  archive* a = archive_write_new();
  archive_write_set_format_raw(a);
  ASSERT_EQ(archive_write_add_filter(a, filter), ARCHIVE_OK) << archive_error_string(a);
  ASSERT_EQ(archive_write_open_filename(a, file.string().c_str()), ARCHIVE_OK);
  archive_entry* entry = archive_entry_new();
  archive_entry_set_pathname(entry, "project.tar");
  archive_entry_set_filetype(entry, AE_IFREG);
  ASSERT_EQ(archive_write_header(a, entry), ARCHIVE_OK);
  archive_write_data(a, tar.data(), tar.size());
  archive_entry_free(entry);
  archive_write_close(a);
  archive_write_free(a);
}

using lensroom::test::errorOf;

long peakRssKiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

std::string int16Samples(int n) {
  std::string s;
  for (int i = 0; i < n; ++i) {
    const auto v = static_cast<std::int16_t>(i * 7 - 100);
    s.append(reinterpret_cast<const char*>(&v), 2);
  }
  return s;
}
}  // namespace

TEST(Inv3Written, AProjectWrittenByLibarchiveLoads) {
  const fs::path dir = test::scratchDir("inv3-ok");
  writeCompressed(
      dir / "ok.inv3",
      ustar({{"main.plist", plist("int16", 3, 4, 5)}, {"matrix.dat", int16Samples(60)}}),
      ARCHIVE_FILTER_GZIP);
  const LoadedVolume lv = loadVolume(dir / "ok.inv3");
  ASSERT_EQ(lv.frames.size(), 1u);
  EXPECT_EQ(lv.frames[0].dims, glm::ivec3(5, 4, 3));
  EXPECT_EQ(lv.frames[0].minValue, -100.0f);
  EXPECT_EQ(lv.frames[0].maxValue, 59 * 7 - 100.0f);
  // matrix.dat before main.plist: read once the shape is known.
  writeCompressed(
      dir / "late.inv3",
      ustar({{"matrix.dat", int16Samples(60)}, {"main.plist", plist("int16", 3, 4, 5)}}),
      ARCHIVE_FILTER_GZIP);
  EXPECT_EQ(loadVolume(dir / "late.inv3").frames.at(0).voxels, lv.frames[0].voxels);
  fs::remove_all(dir);
}

// A few-KB project whose matrix.dat header claims 4 GiB (the default budget) must be refused from
// the plist's shape before anything of that size is allocated.
TEST(Inv3Written, AMatrixClaimingFourGiBIsRefusedBeforeAllocating) {
  const fs::path dir = test::scratchDir("inv3-claim");
  const std::uint64_t fourGiB = std::uint64_t{4} << 30;
  writeCompressed(
      dir / "claim.inv3",
      ustar({{"main.plist", plist("int16", 3, 4, 5)}, {"matrix.dat", int16Samples(60), fourGiB}}),
      ARCHIVE_FILTER_GZIP);
  writeCompressed(
      dir / "claim-first.inv3",
      ustar({{"matrix.dat", int16Samples(60), fourGiB}, {"main.plist", plist("int16", 3, 4, 5)}}),
      ARCHIVE_FILTER_GZIP);
  EXPECT_LT(fs::file_size(dir / "claim.inv3"), 4096u);
  const long before = peakRssKiB();
  const std::string e = errorOf(dir / "claim.inv3");
  EXPECT_NE(
      e.find("matrix.dat claims 4294967296 bytes but main.plist's shape 3x4x5 of int16 needs 120"),
      std::string::npos)
      << e;
  EXPECT_NE(errorOf(dir / "claim-first.inv3"), "(loaded)");
  EXPECT_LT(peakRssKiB() - before, 64 * 1024) << "the claimed size was allocated";
  fs::remove_all(dir);
}

TEST(Inv3Written, AClaimedSizeThatDisagreesWithTheShapeIsRefused) {
  const fs::path dir = test::scratchDir("inv3-disagree");
  // The header claims 512 MiB, within the budget, for a 3x4x5 int16 shape.
  writeCompressed(dir / "big.inv3",
                  ustar({{"main.plist", plist("int16", 3, 4, 5)},
                         {"matrix.dat", int16Samples(60), std::uint64_t{512} << 20}}),
                  ARCHIVE_FILTER_GZIP);
  const long before = peakRssKiB();
  std::string e = errorOf(dir / "big.inv3");
  EXPECT_NE(
      e.find("matrix.dat claims 536870912 bytes but main.plist's shape 3x4x5 of int16 needs 120"),
      std::string::npos)
      << e;
  EXPECT_LT(peakRssKiB() - before, 64 * 1024) << "the claimed size was allocated";
  // A shape over the memory budget is refused from the plist alone.
  LoadOptions small;
  small.memoryBudgetBytes = 100;
  writeCompressed(
      dir / "ok.inv3",
      ustar({{"main.plist", plist("int16", 3, 4, 5)}, {"matrix.dat", int16Samples(60)}}),
      ARCHIVE_FILTER_GZIP);
  e = errorOf(dir / "ok.inv3", small);
  EXPECT_NE(e.find("memory budget"), std::string::npos) << e;
  fs::remove_all(dir);
}

// Only gzip is read: libarchive's other filters include ones that run external programs.
TEST(Inv3Written, FiltersOtherThanGzipAreRefused) {
  const fs::path dir = test::scratchDir("inv3-filters");
  const std::string tar =
      ustar({{"main.plist", plist("int16", 3, 4, 5)}, {"matrix.dat", int16Samples(60)}});
  const std::pair<int, const char*> filters[] = {{ARCHIVE_FILTER_XZ, "xz.inv3"},
                                                 {ARCHIVE_FILTER_BZIP2, "bzip2.inv3"}};
  for (const auto& [filter, name] : filters) {
    SCOPED_TRACE(name);
    const fs::path file = dir / name;
    writeCompressed(file, tar, filter);
    const std::string e = errorOf(file);
    EXPECT_NE(e.find("not a gzip-compressed tar"), std::string::npos) << e;
  }
  fs::remove_all(dir);
}
