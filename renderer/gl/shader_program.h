#pragma once
// Compiles embedded GLSL (shaders/) into programs. Variants are #defines prepended to the source,
// so a feature a scene does not use is compiled out rather than branched over per sample.
// Sources are assembled with their #include files (shader_source.h); compile and link errors are
// rethrown with the shader file name and line.
#include <GL/glcorearb.h>

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "renderer/gl/shader_source.h"

namespace lensroom::gl {

struct ShaderStage {
  GLenum type;            // GL_VERTEX_SHADER, GL_FRAGMENT_SHADER, GL_COMPUTE_SHADER
  std::string file;       // embedded file name, e.g. "solid.frag.glsl"
  std::string text = {};  // the source when not empty (#line directives in it name lines of
                          // `file`), else the embedded file
  // The source already assembled (e.g. with its region blocks instantiated): used instead of
  // `text` and the embedded file when set.
  std::optional<ShaderSource> assembled = std::nullopt;
};

// An owned GL program object. Must be created and destroyed with a current context.
class ShaderProgram {
 public:
  ShaderProgram() = default;
  ShaderProgram(const std::vector<ShaderStage>& stages, const std::vector<Define>& defines = {});
  ~ShaderProgram();
  ShaderProgram(ShaderProgram&& o) noexcept : id_(std::exchange(o.id_, 0)) {}
  ShaderProgram& operator=(ShaderProgram&& o) noexcept;
  ShaderProgram(const ShaderProgram&) = delete;
  ShaderProgram& operator=(const ShaderProgram&) = delete;

  GLuint id() const { return id_; }
  void use() const;
  GLint uniform(const char* name) const;

 private:
  GLuint id_ = 0;
};

// Compiles a single stage from raw text named `file` (its #include lines expanded).
GLuint compileStage(GLenum type, std::string_view file, std::string_view text,
                    const std::vector<Define>& defines);
// Compiles an assembled source, the defines prepended.
GLuint compileStage(GLenum type, const ShaderSource& source, const std::vector<Define>& defines);

}  // namespace lensroom::gl
