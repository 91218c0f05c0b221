#include "renderer/gl/shader_source.h"

#include <cstdio>
#include <sstream>
#include <utility>

#include <fmt/core.h>

#include "shaders/embedded.h"

namespace lensroom::gl {
namespace {

// The lines of `text`, each without its '\n' (a last line without one counts).
std::vector<std::string_view> splitLines(std::string_view text) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) {
      out.push_back(text.substr(start));
      break;
    }
    out.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

std::string_view trimmed(std::string_view s) {
  const std::size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string_view::npos) return {};
  const std::size_t e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

// The directive's argument when `line` is `#<name> <argument>` (spaces allowed after '#').
bool directive(std::string_view line, std::string_view name, std::string_view* argument) {
  line = trimmed(line);
  if (line.empty() || line.front() != '#') return false;
  line = trimmed(line.substr(1));
  if (line.substr(0, name.size()) != name) return false;
  const std::string_view rest = line.substr(name.size());
  if (!rest.empty() && rest.front() != ' ' && rest.front() != '\t') return false;
  *argument = trimmed(rest);
  return true;
}

int fileIndex(ShaderSource& s, std::string_view name) {
  for (std::size_t i = 0; i < s.files.size(); ++i) {
    if (s.files[i] == name) return static_cast<int>(i);
  }
  s.files.emplace_back(name);
  return static_cast<int>(s.files.size()) - 1;
}

void append(ShaderSource& s, std::string_view line, SourceLine origin) {
  s.text.append(line);
  s.text += '\n';
  s.lines.push_back(origin);
}

void assembleInto(ShaderSource& out, std::string_view file, std::string_view text,
                  const ShaderLookup& lookup, std::vector<std::string>& stack) {
  const int index = fileIndex(out, file);
  stack.emplace_back(file);
  int lineNo = 1;
  for (const std::string_view line : splitLines(text)) {
    std::string_view arg;
    if (directive(line, "include", &arg)) {
      const std::string where = fmt::format("shaders/{}:{}", file, lineNo);
      if (arg.size() < 2 || arg.front() != '"' || arg.back() != '"') {
        throw ShaderError(where + ": #include needs a quoted file name");
      }
      const std::string_view name = arg.substr(1, arg.size() - 2);
      for (const std::string& open : stack) {
        if (open == name) throw ShaderError(where + ": \"" + open + "\" includes itself");
      }
      std::string_view included;
      try {
        included = lookup(name);
      } catch (const std::out_of_range&) {
        throw ShaderError(where + ": no shader file \"" + std::string(name) + "\" to include");
      }
      assembleInto(out, name, included, lookup, stack);
      ++lineNo;
      continue;
    }
    if (directive(line, "line", &arg)) {
      // Consumed: the map carries it (the driver sees physical lines only).
      int n = 0;
      if (std::sscanf(std::string(arg).c_str(), "%d", &n) == 1) {
        lineNo = n;
        continue;
      }
    }
    append(out, line, {index, lineNo, -1});
    ++lineNo;
  }
  stack.pop_back();
}

void replaceAll(std::string& s, std::string_view token, const std::string& value) {
  for (std::size_t pos = s.find(token); pos != std::string::npos;
       pos = s.find(token, pos + value.size())) {
    s.replace(pos, token.size(), value);
  }
}

}  // namespace

std::string ShaderSource::where(int line) const {
  if (line < 1 || line > static_cast<int>(lines.size())) return "";
  const SourceLine& l = lines[static_cast<std::size_t>(line - 1)];
  const std::string& file = files.at(static_cast<std::size_t>(l.file));
  if (l.line == 0) return fmt::format("shaders/{} (preamble)", file);
  if (l.region >= 0) return fmt::format("shaders/{}:{} (region {})", file, l.line, l.region);
  return fmt::format("shaders/{}:{}", file, l.line);
}

ShaderLookup embeddedShaders() {
  return [](std::string_view name) { return shaders::get(name).text; };
}

ShaderSource assembleShader(std::string_view file, std::string_view text,
                            const ShaderLookup& lookup) {
  ShaderSource out;
  std::vector<std::string> stack;
  assembleInto(out, file, text, lookup, stack);
  return out;
}

ShaderSource assembleShader(std::string_view file) {
  return assembleShader(file, shaders::get(file).text);
}

ShaderSource withPreamble(const ShaderSource& source, const std::vector<Define>& defines) {
  ShaderSource out;
  out.files = source.files;
  if (out.files.empty()) out.files.emplace_back("?");
  append(out, "#version 450 core", {0, 0, -1});
  for (const Define& d : defines) append(out, "#define " + d.name + " " + d.value, {0, 0, -1});
  out.text += source.text;
  out.lines.insert(out.lines.end(), source.lines.begin(), source.lines.end());
  return out;
}

ShaderSource expandRegionBlocks(const ShaderSource& source,
                                const std::vector<RegionSlots>& regions) {
  const std::vector<std::string_view> lines = splitLines(source.text);
  ShaderSource out;
  out.files = source.files;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    append(out, lines[i], source.lines[i]);
    if (trimmed(lines[i]) != "// @region begin") continue;
    std::size_t end = i + 1;
    while (end < lines.size() && trimmed(lines[end]) != "// @region end") ++end;
    if (end == lines.size()) {
      throw ShaderError(source.where(static_cast<int>(i) + 1) + ": @region begin without end");
    }
    for (const RegionSlots& r : regions) {
      const std::pair<std::string_view, int> subs[] = {
          {"@R", r.region}, {"@D", r.datasetSlot}, {"@T", r.tfSlot}};
      for (std::size_t k = i + 1; k < end; ++k) {
        std::string line(lines[k]);
        for (const auto& [token, value] : subs) replaceAll(line, token, std::to_string(value));
        SourceLine origin = source.lines[k];
        origin.region = r.region;
        append(out, line, origin);
      }
    }
    append(out, lines[end], source.lines[end]);
    i = end;
  }
  return out;
}

std::string annotateInfoLog(std::string_view log, const ShaderSource& source) {
  // Parsed with sscanf rather than std::regex, whose GCC 12 code trips -Wmaybe-uninitialized
  // under the sanitizer presets. The source-string number is ignored: the text is one string.
  const std::string fallback =
      "shaders/" + (source.files.empty() ? std::string("?") : source.files.front());
  const auto located = [&](int lineNo, const std::string& column, std::string_view rest) {
    if (lineNo < 1 || lineNo > static_cast<int>(source.lines.size())) {
      return fmt::format("{}:{}{}: {}\n", fallback, lineNo, column, rest);
    }
    const SourceLine& l = source.lines[static_cast<std::size_t>(lineNo - 1)];
    const std::string file = "shaders/" + source.files.at(static_cast<std::size_t>(l.file));
    if (l.line == 0) return fmt::format("{}: (preamble line {}) {}\n", file, lineNo, rest);
    const std::string note = l.region >= 0 ? fmt::format("(region {}) ", l.region) : "";
    return fmt::format("{}:{}{}: {}{}\n", file, l.line, column, note, rest);
  };
  std::ostringstream out;
  std::istringstream in{std::string(log)};
  std::string line;
  while (std::getline(in, line)) {
    int src = 0, lineNo = 0, column = 0, rest = -1;
    char severity[16] = {};
    if (std::sscanf(line.c_str(), " %d:%d(%d): %n", &src, &lineNo, &column, &rest) == 3 &&
        rest >= 0) {  // Mesa: "0:12(3): error: ..."
      out << located(lineNo, fmt::format(":{}", column), line.substr(rest));
    } else if (rest = -1; std::sscanf(line.c_str(), " %d(%d) : %n", &src, &lineNo, &rest) == 2 &&
                          rest >= 0) {  // NVIDIA: "0(12) : error C0000: ..."
      out << located(lineNo, "", line.substr(rest));
    } else if (rest = -1; std::sscanf(line.c_str(), " %15[A-Z]: %d:%d: %n", severity, &src, &lineNo,
                                      &rest) == 3 &&
                          rest >= 0) {  // glslang: "ERROR: 0:12: 'x' : undeclared identifier"
      out << located(lineNo, "", fmt::format("{}: {}", severity, line.substr(rest)));
    } else if (!line.empty()) {
      out << fallback << ": " << line << "\n";
    }
  }
  return out.str();
}

std::string annotateInfoLog(std::string_view log, std::string_view file) {
  ShaderSource plain;
  plain.files.emplace_back(file);
  return annotateInfoLog(log, plain);
}

}  // namespace lensroom::gl
