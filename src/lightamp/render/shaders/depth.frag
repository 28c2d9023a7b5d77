// Depth pre-pass: no colour, only the depth buffer (lit.vert does the rest).
void main() {
}
