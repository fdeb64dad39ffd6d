"""Averages the tensors of several safetensors exports of one model (same names, shapes and
dtypes), element by element, and writes the mean in each tensor's own dtype. Pure Python (no
numpy), for a one-off weight-averaging (SWA-style) check on exports of one training run.

usage: python3 average.py OUT.safetensors IN1.safetensors IN2.safetensors ..."""
import json, struct, sys

FMT = {"F16": ("e", 2), "F32": ("f", 4)}

def load(path):
    raw = open(path, "rb").read()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    return header, raw[8 + n:]

out, inputs = sys.argv[1], sys.argv[2:]
loaded = [load(p) for p in inputs]
header, _ = loaded[0]
for h, _ in loaded[1:]:
    if {k: (v["dtype"], v["shape"]) for k, v in h.items() if k != "__metadata__"} != \
       {k: (v["dtype"], v["shape"]) for k, v in header.items() if k != "__metadata__"}:
        sys.exit("exports differ in their tensors")
names = sorted((k for k in header if k != "__metadata__"), key=lambda k: header[k]["data_offsets"][0])
body, offset, new_header = bytearray(), 0, {"__metadata__": header["__metadata__"]}
for name in names:
    dtype, shape = header[name]["dtype"], header[name]["shape"]
    code, size = FMT[dtype]
    count = 1
    for d in shape:
        count *= d
    sums = None  # starting from the first export keeps its signed zeros: one input is a copy
    for h, data in loaded:
        a, b = h[name]["data_offsets"]
        values = struct.unpack(f"<{count}{code}", data[a:b])
        sums = list(values) if sums is None else [s + x for s, x in zip(sums, values)]
    body += struct.pack(f"<{count}{code}", *(s / len(loaded) for s in sums))
    new_header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [offset, offset + count * size]}
    offset += count * size
text = json.dumps(new_header, separators=(",", ":")).encode()
text += b" " * (-len(text) % 8)
with open(out, "wb") as f:
    f.write(struct.pack("<Q", len(text)) + text + body)
print(f"averaged {len(inputs)} exports, {len(names)} tensors, into {out}")
