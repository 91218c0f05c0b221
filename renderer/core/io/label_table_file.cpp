#include "renderer/core/io/label_table_file.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <string>

namespace lensroom {

namespace fs = std::filesystem;

namespace {

// Far above any real table (FreeSurfer's is ~100 KB): a larger file is not one.
constexpr std::uintmax_t kMaxLabelFileBytes = std::uintmax_t{64} << 20;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string stripSuffix(const std::string& name, const std::string& suffix) {
  if (name.size() > suffix.size() &&
      lower(name.substr(name.size() - suffix.size())) == lower(suffix)) {
    return name.substr(0, name.size() - suffix.size());
  }
  return name;
}

}  // namespace

LabelTable loadLabelTable(const fs::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (!fs::exists(file, ec)) throw LabelTableError(name + ": no such file");
  if (!fs::is_regular_file(file, ec)) throw LabelTableError(name + ": not a regular file");
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec) throw LabelTableError(name + ": cannot read its size (" + ec.message() + ")");
  if (size > kMaxLabelFileBytes) {
    throw LabelTableError(name + ": " + std::to_string(size) +
                          " bytes is too large for a label table");
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) throw LabelTableError(name + ": cannot open the file");
  // Read by size: GCC 12 sees a null dereference in istreambuf_iterator at -O3.
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) {
    throw LabelTableError(name + ": read failed");
  }
  return parseLabelTable(bytes, name);
}

LabelTable loadLabelTables(const std::vector<fs::path>& files) {
  LabelTable t;
  for (const auto& f : files) mergeLabelTable(t, loadLabelTable(f));
  return t;
}

std::vector<fs::path> labelFileCandidates(const fs::path& volume) {
  fs::path v = volume;
  if (!v.has_filename()) v = v.parent_path();  // "dir/"
  const fs::path dir = v.parent_path();
  std::vector<fs::path> out;
  auto add = [&](const std::string& name) {
    const fs::path p = dir / name;
    if (std::find(out.begin(), out.end(), p) == out.end()) out.push_back(p);
  };
  std::error_code ec;
  const std::string full = v.filename().string();
  if (fs::is_directory(v, ec)) {
    for (const char* ext : {".lut", ".txt", ".ctbl"}) add(full + ext);
    return out;
  }
  const std::string withExt = stripSuffix(full, ".gz");  // X.nii
  const std::string ext = fs::path(withExt).extension().string();
  const std::string stem = ext.empty() ? withExt : withExt.substr(0, withExt.size() - ext.size());
  if (!ext.empty()) {
    add(withExt + ".lut");
    add(withExt + ".txt");
  }
  for (const char* e : {".lut", ".txt", ".ctbl"}) add(stem + e);
  return out;
}

std::vector<fs::path> labelFilesBeside(const fs::path& volume) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& p : labelFileCandidates(volume)) {
    if (fs::is_regular_file(p, ec)) out.push_back(p);
  }
  return out;
}

}  // namespace lensroom
