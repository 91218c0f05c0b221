#include "renderer/core/label_table.h"

#include <algorithm>
#include <cctype>
#include <charconv>

namespace lensroom {

namespace {

constexpr std::size_t kLutBytes = 768;  // 256 entries x (r, g, b), planar

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool startsWith(std::string_view s, std::string_view prefix) {
  return s.size() >= prefix.size() && s.substr(0, prefix.size()) == prefix;
}

// One line of a text table: its 1-based number and its whitespace-separated fields.
struct Line {
  int number = 0;
  std::vector<std::string_view> fields;
};

std::string_view trimmed(std::string_view s) {
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; };
  while (!s.empty() && space(s.front())) s.remove_prefix(1);
  while (!s.empty() && space(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    const std::size_t begin = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t') ++i;
    if (i > begin) out.push_back(s.substr(begin, i - begin));
  }
  return out;
}

// The data lines: blank lines and "#" comments skipped, CR LF endings accepted.
std::vector<Line> dataLines(std::string_view text) {
  std::vector<Line> out;
  int number = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    ++number;
    const std::string_view line = trimmed(text.substr(pos, end - pos));
    if (!line.empty() && line.front() != '#') out.push_back({number, split(line)});
    if (end == text.size()) break;
    pos = end + 1;
  }
  return out;
}

std::string_view firstLine(std::string_view text) {
  if (startsWith(text, "\xEF\xBB\xBF")) text.remove_prefix(3);  // a UTF-8 byte order mark
  return trimmed(text.substr(0, std::min(text.find('\n'), text.size())));
}

[[noreturn]] void failAt(const std::string& source, int line, const std::string& what) {
  throw LabelTableError(source + ":" + std::to_string(line) + ": " + what);
}

long long wholeNumber(std::string_view field, const char* what, const std::string& source,
                      int line) {
  long long v = 0;
  const char* end = field.data() + field.size();
  if (!field.empty() && field.front() == '+') field.remove_prefix(1);
  const auto [p, ec] = std::from_chars(field.data(), end, v);
  if (ec != std::errc() || p != end || field.empty()) {
    failAt(source, line, "\"" + std::string(field) + "\" is not a whole number (" + what + ")");
  }
  return v;
}

std::uint8_t channel(std::string_view field, const char* what, const std::string& source,
                     int line) {
  const long long v = wholeNumber(field, what, source, line);
  if (v < 0 || v > 255) {
    failAt(source, line, std::string(what) + " " + std::to_string(v) + " out of range (0..255)");
  }
  return static_cast<std::uint8_t>(v);
}

const char* columnsOf(LabelFormat f) {
  switch (f) {
    case LabelFormat::MricronNames:
      return "index name [code]";
    case LabelFormat::FreeSurfer:
      return "id name R G B A";
    case LabelFormat::Slicer:
      return "id name r g b a";
    case LabelFormat::MricronLut:
      break;
  }
  return "";
}

}  // namespace

const Label* LabelTable::find(int id) const {
  auto it = labels.find(id);
  return it == labels.end() ? nullptr : &it->second;
}

const char* labelFormatName(LabelFormat f) {
  switch (f) {
    case LabelFormat::MricronLut:
      return "mricron LUT";
    case LabelFormat::MricronNames:
      return "mricron label names";
    case LabelFormat::FreeSurfer:
      return "FreeSurfer colour table";
    case LabelFormat::Slicer:
      return "Slicer colour table";
  }
  return "?";
}

LabelFormat detectLabelFormat(std::string_view bytes, const std::string& sourceName) {
  const std::string name = lower(sourceName);
  if (endsWith(name, ".lut")) return LabelFormat::MricronLut;
  if (endsWith(name, ".ctbl")) return LabelFormat::Slicer;
  const std::string_view first = firstLine(bytes);
  if (startsWith(first, "# Color table file")) return LabelFormat::Slicer;
  if (startsWith(first, "# Color procedural file")) {
    throw LabelTableError(sourceName +
                          ": a continuous colour map (\"# Color procedural file\"), not a label "
                          "table");
  }
  const std::vector<Line> lines = dataLines(bytes);
  if (lines.empty()) throw LabelTableError(sourceName + ": no labels in the file");
  const std::size_t n = lines.front().fields.size();
  if (n == 2 || n == 3) return LabelFormat::MricronNames;
  if (n == 6) return LabelFormat::FreeSurfer;
  failAt(sourceName, lines.front().number,
         "not a label table: expected the columns \"index name [code]\" (mricron) or \"id name R "
         "G B A\" (FreeSurfer), found " +
             std::to_string(n) + " columns");
}

LabelTable parseMricronLut(std::string_view bytes, const std::string& sourceName) {
  if (bytes.size() != kLutBytes) {
    throw LabelTableError(sourceName +
                          ": a mricron .lut holds 768 bytes (256 red, then 256 green, then 256 "
                          "blue), this one " +
                          std::to_string(bytes.size()));
  }
  LabelTable t;
  t.sources.push_back(sourceName);
  for (int id = 0; id < 256; ++id) {
    Label l;
    l.r = static_cast<std::uint8_t>(bytes[static_cast<std::size_t>(id)]);
    l.g = static_cast<std::uint8_t>(bytes[static_cast<std::size_t>(256 + id)]);
    l.b = static_cast<std::uint8_t>(bytes[static_cast<std::size_t>(512 + id)]);
    l.a = id == 0 ? 0 : 255;  // entry 0 is the background
    l.hasColour = true;
    t.labels[id] = l;
  }
  return t;
}

LabelTable parseLabelText(std::string_view text, LabelFormat format,
                          const std::string& sourceName) {
  if (format == LabelFormat::MricronLut) return parseMricronLut(text, sourceName);
  LabelTable t;
  t.sources.push_back(sourceName);
  std::map<int, int> firstLineOf;  // id -> the line that gave it
  for (const Line& line : dataLines(text)) {
    const auto& f = line.fields;
    const bool names = format == LabelFormat::MricronNames;
    if (names ? (f.size() != 2 && f.size() != 3) : f.size() != 6) {
      failAt(sourceName, line.number,
             std::string("expected the columns \"") + columnsOf(format) + "\" (" +
                 labelFormatName(format) + "), found " + std::to_string(f.size()));
    }
    const long long id = wholeNumber(f[0], "the label id", sourceName, line.number);
    if (id < 0 || id > kMaxLabelId) {
      failAt(sourceName, line.number,
             "label id " + std::to_string(id) + " out of range (0.." + std::to_string(kMaxLabelId) +
                 ")");
    }
    const int key = static_cast<int>(id);
    if (auto it = firstLineOf.find(key); it != firstLineOf.end()) {
      failAt(sourceName, line.number,
             "label id " + std::to_string(id) + " given twice (first on line " +
                 std::to_string(it->second) + ")");
    }
    firstLineOf[key] = line.number;
    Label l;
    l.name = std::string(f[1]);
    if (names) {
      if (f.size() == 3) wholeNumber(f[2], "the code", sourceName, line.number);
    } else {
      l.r = channel(f[2], "red", sourceName, line.number);
      l.g = channel(f[3], "green", sourceName, line.number);
      l.b = channel(f[4], "blue", sourceName, line.number);
      const std::uint8_t a = channel(f[5], "alpha", sourceName, line.number);
      // FreeSurfer's column is a transparency (its tables write 0 for every opaque label).
      l.a = format == LabelFormat::FreeSurfer ? static_cast<std::uint8_t>(255 - a) : a;
      l.hasColour = true;
    }
    t.labels[key] = l;
  }
  if (t.labels.empty()) throw LabelTableError(sourceName + ": no labels in the file");
  return t;
}

LabelTable parseLabelTable(std::string_view bytes, const std::string& sourceName) {
  return parseLabelText(bytes, detectLabelFormat(bytes, sourceName), sourceName);
}

void mergeLabelTable(LabelTable& into, const LabelTable& from) {
  for (const auto& [id, l] : from.labels) {
    auto [it, inserted] = into.labels.emplace(id, l);
    if (inserted) continue;
    Label& have = it->second;
    if (have.name.empty()) have.name = l.name;
    if (!have.hasColour && l.hasColour) {
      have.r = l.r, have.g = l.g, have.b = l.b, have.a = l.a;
      have.hasColour = true;
    }
  }
  into.sources.insert(into.sources.end(), from.sources.begin(), from.sources.end());
}

}  // namespace lensroom
