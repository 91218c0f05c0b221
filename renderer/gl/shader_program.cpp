#include "renderer/gl/shader_program.h"

#include "shaders/embedded.h"

namespace lensroom::gl {

GLuint compileStage(GLenum type, const ShaderSource& source, const std::vector<Define>& defines) {
  // One string: drivers number lines from the start of it, and the line map names their files.
  const ShaderSource full = withPreamble(source, defines);
  const char* text = full.text.c_str();
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &text, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    GLint len = 0;
    glGetShaderiv(shader, GL_INFO_LOG_LENGTH, &len);
    std::string log(static_cast<std::size_t>(len > 0 ? len : 1), '\0');
    glGetShaderInfoLog(shader, len, nullptr, log.data());
    glDeleteShader(shader);
    throw ShaderError("GLSL compile error:\n" + annotateInfoLog(log.c_str(), full));
  }
  return shader;
}

GLuint compileStage(GLenum type, std::string_view file, std::string_view text,
                    const std::vector<Define>& defines) {
  return compileStage(type, assembleShader(file, text), defines);
}

ShaderProgram::ShaderProgram(const std::vector<ShaderStage>& stages,
                             const std::vector<Define>& defines) {
  std::vector<GLuint> shaders;
  std::string files;
  try {
    for (const ShaderStage& st : stages) {
      if (st.assembled) {
        shaders.push_back(compileStage(st.type, *st.assembled, defines));
      } else {
        shaders.push_back(compileStage(
            st.type, st.file,
            st.text.empty() ? shaders::get(st.file).text : std::string_view(st.text), defines));
      }
      files += (files.empty() ? "" : ", ") + st.file;
    }
  } catch (...) {
    for (GLuint s : shaders) glDeleteShader(s);
    throw;
  }
  id_ = glCreateProgram();
  for (GLuint s : shaders) glAttachShader(id_, s);
  glLinkProgram(id_);
  for (GLuint s : shaders) glDeleteShader(s);
  GLint ok = GL_FALSE;
  glGetProgramiv(id_, GL_LINK_STATUS, &ok);
  if (ok != GL_TRUE) {
    GLint len = 0;
    glGetProgramiv(id_, GL_INFO_LOG_LENGTH, &len);
    std::string log(static_cast<std::size_t>(len > 0 ? len : 1), '\0');
    glGetProgramInfoLog(id_, len, nullptr, log.data());
    glDeleteProgram(id_);
    id_ = 0;
    throw ShaderError("GLSL link error (" + files + "):\n" + log.c_str());
  }
}

ShaderProgram::~ShaderProgram() {
  if (id_ != 0) glDeleteProgram(id_);
}

ShaderProgram& ShaderProgram::operator=(ShaderProgram&& o) noexcept {
  if (this != &o) {
    if (id_ != 0) glDeleteProgram(id_);
    id_ = std::exchange(o.id_, 0);
  }
  return *this;
}

void ShaderProgram::use() const {
  glUseProgram(id_);
}

GLint ShaderProgram::uniform(const char* name) const {
  return glGetUniformLocation(id_, name);
}

}  // namespace lensroom::gl
