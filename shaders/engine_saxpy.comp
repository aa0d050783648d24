// engine_saxpy: y[i] = a * x[i] + y[i] for i < n. The engine's self-test kernel.
// Bindings: 0 x (float[], read), 1 y (float[], read/write).
// Push constants: float a; uint n (8 bytes).
// Local size: 64 x 1 x 1; one invocation per element, out-of-range invocations return.
// Reference: vkfusion.reference.engine.saxpy
#version 450

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer X { float x[]; };
layout(std430, binding = 1) buffer Y { float y[]; };

layout(push_constant) uniform Push {
    float a;
    uint n;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.n) return;
    y[i] = pc.a * x[i] + y[i];
}
