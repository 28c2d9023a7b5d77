#version 330 core
// Screen tiles for the deferred lighting pass: corners in pixels (window coordinates),
// at the far plane (window depth 1, the depth buffer's clear value): with the depth test
// ">" the pass shades only pixels where something was drawn.
uniform vec2 u_viewport;  // width, height, pixels
in vec2 in_pixel;

void main() {
    gl_Position = vec4(in_pixel / u_viewport * 2.0 - 1.0, 1.0, 1.0);
}
