"""Write a C++ source embedding SPIR-V files as uint32 arrays (used by the CMake build).

usage: embed_spirv.py OUT.cpp A.spv [B.spv ...]; each module is named after its file stem.
"""
import pathlib
import sys


def main(out_path: str, spv_paths: list[str]) -> None:
    lines = ['#include "embedded_shaders.hpp"', "", "namespace vkf {", "namespace {"]
    names = []
    for path in sorted(spv_paths):
        data = pathlib.Path(path).read_bytes()
        if len(data) % 4:
            raise SystemExit(f"{path}: size {len(data)} is not a multiple of 4")
        name = pathlib.Path(path).stem
        words = [int.from_bytes(data[i:i + 4], "little") for i in range(0, len(data), 4)]
        body = ",".join(f"0x{w:08x}u" for w in words)
        lines.append(f"const uint32_t k_{name}[] = {{{body}}};")
        names.append(name)
    lines += ["}  // namespace", "", "const std::vector<EmbeddedShader>& embedded_shaders() {",
              "    static const std::vector<EmbeddedShader> table = {"]
    lines += [f'        {{"{n}", k_{n}, sizeof(k_{n}) / sizeof(uint32_t)}},' for n in names]
    lines += ["    };", "    return table;", "}", "", "}  // namespace vkf", ""]
    pathlib.Path(out_path).write_text("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
