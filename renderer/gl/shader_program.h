#pragma once
// Compiles embedded GLSL (shaders/) into programs. Variants are #defines prepended to the source,
// so a feature a scene does not use is compiled out rather than branched over per sample.
// Compile and link errors are rethrown with the shader file name and line.
#include <GL/glcorearb.h>

#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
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

struct ShaderStage {
  GLenum type;            // GL_VERTEX_SHADER, GL_FRAGMENT_SHADER, GL_COMPUTE_SHADER
  std::string file;       // embedded file name, e.g. "solid.frag.glsl"
  std::string text = {};  // the source when not empty (e.g. the file after instantiation; it
                          // keeps the file's line numbers through #line), else the embedded file
};

// Rewrites a driver info log ("0:12(3): error: ..." from Mesa, "0(12) : error ..." from NVIDIA)
// so that each line names `shaders/file:line`.
std::string annotateInfoLog(std::string_view log, std::string_view file);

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

// Compiles a single stage from raw text (used by tests of the error path).
GLuint compileStage(GLenum type, std::string_view file, std::string_view text,
                    const std::vector<Define>& defines);

}  // namespace lensroom::gl
