#pragma once
// A shader's text as the driver compiles it, assembled from the embedded files of shaders/
// without GL (so tests and glslangValidator can assemble every variant without a context).
//
// Assembly replaces each `#include "name.glsl"` line by that file's text (recursively) and keeps,
// for every line of the result, the file and line it came from. The text handed to the driver
// holds no #line directive: Mesa ignores the source-string number of `#line N S` in its messages,
// so a file could not be told from its line numbers; the line map names both, for any driver.
// A `#line N` in the input is honoured by the map (the next line is line N of the same file).
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace lensroom::gl {

class ShaderError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Define {
  std::string name;
  std::string value = "1";
};

// Where one line of an assembled shader came from.
struct SourceLine {
  int file = 0;     // index into ShaderSource::files
  int line = 0;     // 1-based line in that file; 0 for the generated preamble
  int region = -1;  // the region a "@region" block was instantiated for, else -1
};

struct ShaderSource {
  std::string text;                // lines end in '\n'
  std::vector<std::string> files;  // file names in shaders/ (the first: the one assembled)
  std::vector<SourceLine> lines;   // lines[i] is line i + 1 of text

  // "shaders/raycast.glsl:12", or "shaders/<file>:12 (region 3)" for an instantiated region
  // block; "shaders/<file> (preamble)" for the #version and #define lines; "" past the end.
  std::string where(int line) const;
};

// The text of an embedded file by name; throws std::out_of_range when there is none.
using ShaderLookup = std::function<std::string_view(std::string_view name)>;
ShaderLookup embeddedShaders();

// `text`, named `file`, with its #include lines expanded. Throws ShaderError naming the file and
// line of an #include that names no file (or includes itself, directly or not).
ShaderSource assembleShader(std::string_view file, std::string_view text,
                            const ShaderLookup& lookup = embeddedShaders());
// The embedded file `file`, assembled.
ShaderSource assembleShader(std::string_view file);

// The shader with "#version 450 core" and one "#define NAME VALUE" line per define before it.
ShaderSource withPreamble(const ShaderSource& source, const std::vector<Define>& defines);

// One instantiation of the "@region" blocks: @R, @D and @T replaced by the region (0 context ..
// 3 focus, 4.. the shown lenses), its dataset slot and its transfer-function slot.
struct RegionSlots {
  int region = 0, datasetSlot = 0, tfSlot = 0;
};
// Each block between a line "// @region begin" and a line "// @region end" instantiated once per
// entry of `regions`, in order; the marker lines are kept. A block without its end is a
// ShaderError.
ShaderSource expandRegionBlocks(const ShaderSource& source,
                                const std::vector<RegionSlots>& regions);

// Rewrites a driver or glslangValidator info log ("0:12(3): error: ..." from Mesa, "0(12) : error
// ..." from NVIDIA, "ERROR: 0:12: ..." from glslang) so that each message names the file and
// line of `source` it is about (ShaderSource::where()).
std::string annotateInfoLog(std::string_view log, const ShaderSource& source);
// As above for a log about one file compiled as it is (driver line = the file's own line).
std::string annotateInfoLog(std::string_view log, std::string_view file);

}  // namespace lensroom::gl
