#!/usr/bin/python3
"""Writes the seed corpora under tests/fuzz/corpus/TARGET (run from the repository root).

Seeds are small valid inputs of each format, plus a few near misses; libFuzzer grows its own
corpus from them (./lensroom fuzz keeps that under build/fuzz/corpus, not in the repository).
Needs python3-pydicom for the DICOM seed. The snapshot seed is the checkpoint of a fresh
session (a server on the built-in phantom), with the phantom shrunk to 8 voxels.
"""
import gzip, io, json, os, struct, sys, tarfile

root = os.path.join("tests", "fuzz", "corpus")

def put(target, name, data):
    d = os.path.join(root, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

# client messages: one of every type, and near misses
msgs = [
    {"type": "hello", "protocol": 1, "token": "3f9c0d2a7b1e4c58a6d9e0f1b2c3d4e5", "name": "Dr. Rad", "seq": 0},
    {"type": "subscribe", "views": ["self", "birdseye"], "seq": 1},
    {"type": "lens_pose", "position": [12.5, -30, 4], "orientation": [0.9239, 0, 0.3827, 0], "device_time_us": 81234567, "seq": 2},
    {"type": "lens_nudge", "target": "sur", "translate_mm": [0, 0, 2], "rotate_rad": [0, 0.1, 0], "seq": 5},
    {"type": "slice_scroll", "delta": 0.05},
    {"type": "set_assignment", "region": "focus", "mode": "subvolume", "chromadepth": True, "subvolume": [0.1, 0.9], "seq": 6},
    {"type": "set_preset", "name": "focus-context", "context": "head", "focus_tf": "warm"},
    {"type": "trace", "span_s": 3, "paused": False, "enabled": True, "w_user": 0.35, "distance_weight": True},
    {"type": "sculpt", "action": "save", "seq": 7},
    {"type": "camera", "view": "birdseye", "projection": "perspective", "eye": [0, -300, 0], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 30},
    {"type": "viewport", "view": "self", "width": 640, "height": 480},
    {"type": "take_control", "target": "sur", "seq": 3},
    {"type": "release_control", "target": "sur"},
    {"type": "lock", "target": "sur", "depth_only": True, "seq": 4},
    {"type": "lock", "target": "sur", "translation": [True, False, True], "rotation": [False, False, False]},
    {"type": "copy_lens", "target": "sur"},
]
for i, m in enumerate(msgs):
    put("client_message", "%02d-%s.json" % (i, m["type"]), json.dumps(m))
put("client_message", "90-bad-quaternion.json", '{"type":"lens_pose","position":[0,0,0],"orientation":[2,0,0,0]}')
put("client_message", "91-unknown-member.json", '{"type":"lens_nudge","translate_mm":[1,0,0],"x":1}')
put("client_message", "92-nan.json", '{"type":"lens_pose","position":[NaN,0,0],"orientation":[1,0,0,0]}')

# frame header: v1, 96 bytes (protocol/README.md "Frames"), then a few payload bytes
def header(payload_len, width=64, height=48, hlen=96):
    h = struct.pack("<IHHIIQqqffffffffffHHHHI8x", 0x4D46524C, 1, hlen, 1, 3, 7, 12, 5230000,
                    10.0, 0.5, 0.1, 120.0, 0.2, 0.6, 0.4, 0.0, 1.0, 0.0, width, height, 1, 85, payload_len)
    return h
put("frame_header", "valid", header(4) + b"\xff\xd8\xff\xd9")
put("frame_header", "short", header(4)[:40])
put("frame_header", "long-header", header(4, hlen=128) + bytes(32) + b"\xff\xd8\xff\xd9")

# server config
with open(os.path.join("deploy", "lensroom.example.json")) as f:
    put("server_config", "example.json", f.read())
put("server_config", "empty.json", "{}")
put("server_config", "authority.json", json.dumps({"authority": [{"actor": "surgeon", "action": "sculpt", "target": "session", "effect": "deny", "why": "x"}]}))

# scene files: the repository's own scenes
for name in sorted(os.listdir("scenes")):
    if name.endswith(".json"):
        with open(os.path.join("scenes", name)) as f:
            put("scene_file", name, f.read())

# journals: the committed test journals
for name in sorted(os.listdir(os.path.join("tests", "journals"))):
    with open(os.path.join("tests", "journals", name), "rb") as f:
        data = f.read()
    put("journal_records", name, data)
    put("journal_recovery", name, data)
    put("journal_records", name + ".torn", data[: len(data) * 2 // 3])

# snapshot: lensroom-serve's checkpoint of a fresh session, passed as SNAPSHOT=path
snap = os.environ.get("SNAPSHOT")
if snap:
    with open(snap) as f:
        doc = json.load(f)["session"]
    for d in doc["scene"]["datasets"]:
        if "phantom_size" in d:
            d["phantom_size"] = 8
    put("snapshot", "fresh.json", json.dumps(doc))
    doc["sculpt_saved"] = [{"shape": "box", "position": [0, 0, 0], "orientation": [1, 0, 0, 0], "size": [10, 10, 10]}]
    doc["undo"] = [{"kind": "save", "solids": doc["sculpt_saved"]}]
    put("snapshot", "one-save.json", json.dumps(doc))

# NIfTI-1: 4x4x4 uint8
def nifti(dims=(4, 4, 4), datatype=2, bitpix=8, vox_offset=352.0):
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, dims[0], dims[1], dims[2], 1, 1, 1, 1)
    struct.pack_into("<hh", h, 70, datatype, bitpix)
    struct.pack_into("<8f", h, 76, 1, 1, 1, 1, 1, 1, 1, 1)
    struct.pack_into("<f", h, 108, vox_offset)
    struct.pack_into("<ff", h, 112, 1.0, 0.0)  # scl_slope, scl_inter
    struct.pack_into("<hh", h, 252, 0, 1)  # qform_code, sform_code
    struct.pack_into("<4f", h, 280, 1, 0, 0, 0)
    struct.pack_into("<4f", h, 296, 0, 1, 0, 0)
    struct.pack_into("<4f", h, 312, 0, 0, 1, 0)
    h[344:348] = b"n+1\0"
    n = dims[0] * dims[1] * dims[2] * bitpix // 8
    return bytes(h) + bytes(4) + bytes(range(n % 256)) * (n // 256) + bytes(range(n % 256))[: n % 256]
put("nifti", "uint8-4x4x4.nii", nifti())
put("nifti", "int16-4x4x4.nii", nifti(datatype=4, bitpix=16))
put("nifti", "huge-dims.nii", nifti()[:42] + struct.pack("<3h", 30000, 30000, 30000) + nifti()[48:])

# NRRD: attached raw data
raw = bytes(range(64))
put("nrrd", "uint8.nrrd", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nspace: RAS\n"
    b"space directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (0,0,0)\nencoding: raw\n\n" + raw)
put("nrrd", "gzip.nrrd", b"NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nspacings: 1 1 1\nencoding: gzip\n\n"
    + gzip.compress(bytes(16)))

# DICOM: one 8x8 CT slice written with pydicom
try:
    import pydicom
    from pydicom.dataset import Dataset, FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
    meta.MediaStorageSOPInstanceUID = generate_uid(entropy_srcs=["lensroom-seed"])
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = FileDataset(None, {}, file_meta=meta, preamble=b"\0" * 128)
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID = generate_uid(entropy_srcs=["lensroom-study"])
    ds.SeriesInstanceUID = generate_uid(entropy_srcs=["lensroom-series"])
    ds.Modality = "CT"
    ds.Rows, ds.Columns = 8, 8
    ds.PixelSpacing = [1, 1]
    ds.SliceThickness = 1
    ds.ImagePositionPatient = [0, 0, 0]
    ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
    ds.RescaleSlope, ds.RescaleIntercept = 1, -1024
    ds.PixelData = struct.pack("<64h", *range(64))
    buf = io.BytesIO()
    ds.save_as(buf, write_like_original=False)
    put("dicom", "ct-8x8.dcm", buf.getvalue())
except ImportError:
    print("pydicom missing: no DICOM seed", file=sys.stderr)

# InVesalius .inv3: gzip'd tar of main.plist and matrix.dat (4x4x4 int16)
plist = """<?xml version="1.0" encoding="UTF-8"?>
<plist version="1.0"><dict>
<key>matrix</key><dict><key>dtype</key><string>int16</string><key>filename</key><string>matrix.dat</string>
<key>shape</key><array><integer>4</integer><integer>4</integer><integer>4</integer></array></dict>
<key>spacing</key><array><real>1.0</real><real>1.0</real><real>1.0</real></array>
</dict></plist>
"""
buf = io.BytesIO()
with tarfile.open(fileobj=buf, mode="w:gz") as t:
    for name, data in (("main.plist", plist.encode()), ("matrix.dat", struct.pack("<64h", *range(64)))):
        info = tarfile.TarInfo(name)
        info.size = len(data)
        info.mtime = 0
        t.addfile(info, io.BytesIO(data))
put("inv3", "int16-4x4x4.inv3", buf.getvalue())

# WADO-RS answers: the boundary, a line end, one byte choosing the piece size, the body.
def multipart(boundary, parts, close=True, lf=b"\r\n"):
    s = b""
    for p in parts:
        s += b"--" + boundary + lf + b"Content-Type: application/dicom" + lf + lf + p + lf
    if close:
        s += b"--" + boundary + b"--" + lf
    return s
put("multipart", "two-parts", b"abc123\n\x07" + multipart(b"abc123", [b"DICM" * 8, bytes(40)]))
put("multipart", "cut-off", b"abc123\n\x00" + multipart(b"abc123", [b"DICM" * 8], close=False)[:-5])
put("multipart", "bare-lf", b"b\n\x02" + multipart(b"b", [b"x--b y"], lf=b"\n"))
