#!/usr/bin/python3
"""VTK 9.1 renders the frame our scene describes, with both of its volume mappers.

Usage (needs an X display; bench/vtk.sh runs it under xvfb-run):
  /usr/bin/python3 bench/vtk_peer.py EXPORT.json OUTDIR [--sizes 256,512] [--steps 0.5]
                                     [--image-sample-distances 1] [--frames N] [--warmup N]
                                     [--mappers gpu,fixed]

EXPORT.json comes from `lensroom-bench-error_time_peer export SCENE`: the volume file, its
world-from-voxel matrix, the context TF as piecewise points in data units, the opacity reference
thickness, Phong coefficients, the camera and the background. Every mapper runs at every size,
step (SampleDistance, in our voxels) and image sample distance (VTK's other knob: rays every N
pixels, the image interpolated between them). Writes OUTDIR/vtk-MAPPER-SIZE-stepS-isdD.png and
OUTDIR/vtk.json (median/min/max ms of N frames after the warm-up frames).

How the frame is matched (bench/README.md says where it cannot be):
  * volume: vtkNIFTIImageReader ignores the NIfTI orientation (origin 0, axes as stored; with
    qfac = -1 it reverses the slices), so the volume is placed with a user matrix built from our
    world-from-voxel matrix; scl_slope/inter are not applied by the reader, so TF points are
    mapped into the stored units.
  * TF: the same piecewise-linear colour (RGB space) and opacity points, clamped beyond the ends;
    ScalarOpacityUnitDistance = our opacity_reference_mm (both correct alpha as
    1 - (1 - a)^(step / unit)).
  * sampling: trilinear; AutoAdjustSampleDistances off, SampleDistance = our step in mm (the GPU
    mapper ignores SampleDistance otherwise), ImageSampleDistance as given (min = max = it).
  * shading: ambient/diffuse/specular/power from the scene, VTK's default headlight, two-sided.
  * camera: position, focal point, view up, vertical view angle; background from the scene.
"""
import json
import os
import re
import sys
import time

import vtk  # python3-vtk9


def parse_args(argv):
    opts = {"sizes": [256, 512], "steps": [0.5], "isds": [1.0], "frames": 5, "warmup": 2,
            "mappers": ["gpu", "fixed"]}
    pos = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--sizes", "--steps", "--image-sample-distances", "--frames", "--warmup",
                 "--mappers") and i + 1 < len(argv):
            v = argv[i + 1]
            i += 2
            if a == "--sizes":
                opts["sizes"] = [int(x) for x in v.split(",")]
            elif a == "--steps":
                opts["steps"] = [float(x) for x in v.split(",")]
            elif a == "--image-sample-distances":
                opts["isds"] = [float(x) for x in v.split(",")]
            elif a == "--mappers":
                opts["mappers"] = v.split(",")
            else:
                opts[a[2:]] = int(v)
        else:
            pos.append(a)
            i += 1
    if len(pos) != 2:
        sys.exit(__doc__)
    return pos[0], pos[1], opts


def user_matrix(reader, scene):
    """VTK's image coordinates -> our world: world_from_voxel * voxel_from_vtk."""
    w = scene["world_from_voxel"]
    origin = reader.GetOutput().GetOrigin()
    spacing = reader.GetOutput().GetSpacing()
    nz = scene["dims"][2]
    flip = reader.GetQFac() < 0  # the reader reversed the slice order
    # voxel (i, j, k) from VTK point p: i = (p - o) / s, k = nz - 1 - k' when flipped.
    vox = [[1.0 / spacing[0], 0, 0, -origin[0] / spacing[0]],
           [0, 1.0 / spacing[1], 0, -origin[1] / spacing[1]],
           [0, 0, 1.0 / spacing[2], -origin[2] / spacing[2]],
           [0, 0, 0, 1]]
    if flip:
        vox[2] = [0, 0, -1.0 / spacing[2], nz - 1 + origin[2] / spacing[2]]
    m = vtk.vtkMatrix4x4()
    for r in range(4):
        for c in range(4):
            m.SetElement(r, c, sum(w[r][k] * vox[k][c] for k in range(4)))
    return m


def gl_renderer_string(win):
    caps = win.ReportCapabilities() or ""
    m = re.search(r"OpenGL renderer string:\s*(.*)", caps)
    return m.group(1).strip() if m else "unknown"


def main():
    export_path, out_dir, opts = parse_args(sys.argv[1:])
    with open(export_path) as f:
        scene = json.load(f)
    os.makedirs(out_dir, exist_ok=True)

    reader = vtk.vtkNIFTIImageReader()
    reader.SetFileName(scene["volume"])
    reader.Update()
    slope = reader.GetRescaleSlope() or 1.0
    inter = reader.GetRescaleIntercept()
    to_stored = lambda v: (v - inter) / slope  # noqa: E731 (TF points in the reader's units)
    lo, hi = reader.GetOutput().GetScalarRange()
    ours_lo, ours_hi = scene["value_range"]
    if abs(to_stored(ours_lo) - lo) > 1e-3 * (1 + abs(lo)) or abs(to_stored(ours_hi) - hi) > 1e-3 * (1 + abs(hi)):
        print(f"vtk_peer: warning: VTK reads values {lo}..{hi}, ours {ours_lo}..{ours_hi}", file=sys.stderr)

    ctf = vtk.vtkColorTransferFunction()
    ctf.SetColorSpaceToRGB()
    for v, r, g, b in scene["tf"]["colour"]:
        ctf.AddRGBPoint(to_stored(v), r, g, b)
    otf = vtk.vtkPiecewiseFunction()
    for v, a in scene["tf"]["opacity"]:
        otf.AddPoint(to_stored(v), a)
    light = scene["lighting"]
    if len(light["lights"]) != 1 or light["lights"][0]["direction_view"] != [0.0, 0.0, 1.0]:
        print("vtk_peer: warning: only one headlight is matched", file=sys.stderr)

    prop = vtk.vtkVolumeProperty()
    prop.SetColor(ctf)
    prop.SetScalarOpacity(otf)
    prop.SetScalarOpacityUnitDistance(scene["opacity_reference_mm"])
    prop.SetInterpolationTypeToLinear()
    if scene["shading"]:
        prop.ShadeOn()
    prop.SetAmbient(light["ambient"])
    prop.SetDiffuse(light["diffuse"])
    prop.SetSpecular(light["specular"])
    prop.SetSpecularPower(light["shininess"])

    cam_in = scene["camera"]
    runs = []
    gl_renderer = "unknown"
    # One window for every run: closing and reopening X windows under Xvfb loses the connection.
    win = vtk.vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetMultiSamples(0)
    combos = [(m, size, step, isd) for m in opts["mappers"] for size in opts["sizes"]
              for step in opts["steps"] for isd in opts["isds"]]
    for mapper_name, size, step, isd in combos:
        step_mm = step * scene["finest_spacing_mm"]
        if mapper_name == "gpu":
            mapper = vtk.vtkGPUVolumeRayCastMapper()
            mapper.SetLockSampleDistanceToInputSpacing(False)
            mapper.SetUseJittering(False)
            mapper.SetImageSampleDistance(isd)
            mapper.SetMinimumImageSampleDistance(isd)
            mapper.SetMaximumImageSampleDistance(isd)
        else:
            mapper = vtk.vtkFixedPointVolumeRayCastMapper()
            mapper.SetImageSampleDistance(isd)
            mapper.SetMinimumImageSampleDistance(isd)
            mapper.SetMaximumImageSampleDistance(isd)
            mapper.SetInteractiveSampleDistance(step_mm)
        mapper.SetAutoAdjustSampleDistances(False)
        mapper.SetSampleDistance(step_mm)
        mapper.SetInputConnection(reader.GetOutputPort())
        volume = vtk.vtkVolume()
        volume.SetMapper(mapper)
        volume.SetProperty(prop)
        volume.SetUserMatrix(user_matrix(reader, scene))

        ren = vtk.vtkRenderer()
        ren.SetBackground(*scene["background"])
        ren.TwoSidedLightingOn()
        ren.AddVolume(volume)
        cam = ren.GetActiveCamera()
        if cam_in["projection"] != "perspective":
            sys.exit("vtk_peer: only perspective cameras are matched")
        cam.SetPosition(*cam_in["eye"])
        cam.SetFocalPoint(*cam_in["target"])
        cam.SetViewUp(*cam_in["up"])
        cam.SetViewAngle(cam_in["fov_y_deg"])
        ren.ResetCameraClippingRange()

        win.SetSize(size, size)
        win.AddRenderer(ren)
        for _ in range(opts["warmup"]):
            win.Render()
        if gl_renderer == "unknown":
            gl_renderer = gl_renderer_string(win)
        ms = []
        for _ in range(max(1, opts["frames"])):
            t0 = time.perf_counter()
            win.Render()
            ms.append((time.perf_counter() - t0) * 1e3)
        ms.sort()
        n = len(ms)
        median = ms[n // 2] if n % 2 else 0.5 * (ms[n // 2 - 1] + ms[n // 2])

        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(win)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        png = f"vtk-{mapper_name}-{size}-step{step:g}-isd{isd:g}.png"
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(os.path.join(out_dir, png))
        writer.SetInputConnection(grab.GetOutputPort())
        writer.Write()
        runs.append({"mapper": "gpu" if mapper_name == "gpu" else "fixed-point",
                     "vtk_class": mapper.GetClassName(), "size": size, "step": step,
                     "step_mm": step_mm, "image_sample_distance": isd,
                     "median_ms": median, "min_ms": ms[0],
                     "max_ms": ms[-1], "frames": n, "png": png})
        print(f"vtk {mapper.GetClassName()} {size}x{size} step {step_mm:g} mm, "
              f"image sample distance {isd:g}: "
              f"median {median:.0f} ms (min {ms[0]:.0f}, max {ms[-1]:.0f})", file=sys.stderr)
        mapper.ReleaseGraphicsResources(win)
        win.RemoveRenderer(ren)
        del ren, volume, mapper

    with open(os.path.join(out_dir, "vtk.json"), "w") as f:
        json.dump({"vtk_version": vtk.vtkVersion.GetVTKVersion(), "gl_renderer": gl_renderer,
                   "runs": runs}, f, indent=2)
        f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
