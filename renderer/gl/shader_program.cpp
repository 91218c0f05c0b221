#include "renderer/gl/shader_program.h"

#include <cstdio>
#include <sstream>

#include "shaders/embedded.h"

namespace lensroom::gl {

std::string annotateInfoLog(std::string_view log, std::string_view file) {
  // "#line 1" precedes the file's text, so driver line numbers are the file's own. (Mesa ignores
  // the source-string number of "#line 1 1" in its messages, so it is not used to tell them apart.)
  // Parsed with sscanf rather than std::regex, whose GCC 12 code trips -Wmaybe-uninitialized
  // under the sanitizer presets.
  std::ostringstream out;
  std::istringstream in{std::string(log)};
  std::string line;
  while (std::getline(in, line)) {
    int source = 0, lineNo = 0, column = 0, rest = -1;
    if (std::sscanf(line.c_str(), " %d:%d(%d): %n", &source, &lineNo, &column, &rest) == 3 &&
        rest >= 0) {  // Mesa: "0:12(3): error: ..."
      out << "shaders/" << file << ":" << lineNo << ":" << column << ": " << line.substr(rest)
          << "\n";
    } else if (rest = -1; std::sscanf(line.c_str(), " %d(%d) : %n", &source, &lineNo, &rest) == 2 &&
                          rest >= 0) {  // NVIDIA: "0(12) : error C0000: ..."
      out << "shaders/" << file << ":" << lineNo << ": " << line.substr(rest) << "\n";
    } else if (!line.empty()) {
      out << "shaders/" << file << ": " << line << "\n";
    }
  }
  return out.str();
}

GLuint compileStage(GLenum type, std::string_view file, std::string_view text,
                    const std::vector<Define>& defines) {
  std::string preamble = "#version 450 core\n";
  for (const Define& d : defines) preamble += "#define " + d.name + " " + d.value + "\n";
  preamble += "#line 1 1\n";
  const std::string body(text);
  const char* parts[] = {preamble.c_str(), body.c_str()};
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 2, parts, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    GLint len = 0;
    glGetShaderiv(shader, GL_INFO_LOG_LENGTH, &len);
    std::string log(static_cast<std::size_t>(len > 0 ? len : 1), '\0');
    glGetShaderInfoLog(shader, len, nullptr, log.data());
    glDeleteShader(shader);
    throw ShaderError("GLSL compile error:\n" + annotateInfoLog(log.c_str(), file));
  }
  return shader;
}

ShaderProgram::ShaderProgram(const std::vector<ShaderStage>& stages,
                             const std::vector<Define>& defines) {
  std::vector<GLuint> shaders;
  std::string files;
  try {
    for (const ShaderStage& st : stages) {
      shaders.push_back(compileStage(
          st.type, st.file,
          st.text.empty() ? shaders::get(st.file).text : std::string_view(st.text), defines));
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
