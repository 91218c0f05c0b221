// Writes one uniform colour; the GL smoke test reads it back exactly.
uniform vec4 uColor;
out vec4 fragColor;
void main() { fragColor = uColor; }
