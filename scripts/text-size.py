"""Code size by type from `nm -S -C <elf>` on stdin: the bytes of .text of each omni-core type
whose methods the optimiser kept out of line (what is inlined counts toward its caller), and
the total of omni-core. Used by scripts/test-all on the firmware/nopanic build."""

import sys

sizes: dict[str, int] = {}
for line in sys.stdin:
    parts = line.split(maxsplit=3)
    if len(parts) == 4 and parts[2] in ("t", "T"):
        name = parts[3].split("<")[0]
        sizes[name] = sizes.get(name, 0) + int(parts[1], 16)
for name in sys.argv[1:]:
    print(f"  .text of {name}: {sizes.get(name, 0)} bytes")
total = sum(v for k, v in sizes.items() if k.startswith("omni_core::"))
print(f"  .text of omni_core in all: {total} bytes")
