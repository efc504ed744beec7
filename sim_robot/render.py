"""Headless rendering of the cell: monochrome stereo pair with thin-lens defocus, overhead RGB.

Why it is done this way
-----------------------
* One OpenGL render per camera reads colour AND depth in the same ``mjr_readPixels`` call
  (reversed-Z float depth, ``mjDEPTH_ZEROFAR``), which keeps a defocused stereo pair within
  ~10 ms on the software (llvmpipe) EGL renderer. Images are flipped so that row 0 is the top
  of the image (OpenGL reads bottom-up). Monochrome = ITU-R 601 luminance of the rendered RGB
  (the paper's stereo cameras are monochrome).
* OpenGL samples each pixel at its centre only (multisampling is off for speed), so a small
  blob rendered by OpenGL has a binary edge and its centroid carries a quantisation error of
  up to ~0.3 px. The light spot is the goal point of the servoing experiments, so in the
  monochrome images it is NOT drawn by OpenGL (its geom group is hidden) but composited
  here with its exact pixel-area coverage (8 x 8 ray-sphere samples per pixel, occlusion from
  the depth buffer), like a real sensor integrating over each pixel: saturated white (255)
  where fully covered, partial values on the rim. An intensity-weighted centroid of the spot
  above the local background then matches the true projection to ~0.01 px. (The overhead
  camera and :meth:`StereoRenderer.render_rgb` show the OpenGL sphere.)
* Defocus (thin lens): an object at depth D, with the lens focused at S, focal length f and
  aperture diameter A = f / N is imaged as a blur disc of diameter
  ``c = A f |D - S| / (D (S - f))`` on the sensor, ``c / pixel_pitch`` in pixels. The disc is
  replaced by the Gaussian of equal second moment, sigma = c / 4. The reversed-Z depth buffer
  value z is affine in 1/D, so sigma is an affine function of z followed by abs(): no
  per-pixel division. Before that the depth buffer is max-filtered (nearest surface in a 5x5
  window) so that a sharp object in front of a blurred background keeps a sharp silhouette and
  a blurred foreground bleeds over its edge, as with a real lens (a plain per-pixel blur
  smears the in-focus fingers into the out-of-focus background and biases focus measures).
  The image is blurred at a few quantised sigma levels (0, 0.5, 1, 1.5, 2, 3, 4, 6, 8 px), only
  up to the largest sigma present, and each pixel interpolates between its two neighbouring
  levels with weights linear in variance (sigma^2): exact in the variance sense, and the blur
  is a continuous, monotone function of |D - S| (focus servoing sees a smooth response).
* Focal length (zoom), principal point, pixel pitch and camera pose are read from the model
  and data at every call, so :meth:`sim_robot.physics.CellPhysics.set_optics` acts on
  rendering, defocus and :mod:`sim_robot.truth` alike.
* Optional additive Gaussian sensor noise (grey levels), drawn by OpenCV's generator seeded
  from a caller-provided ``numpy.random.Generator`` (reproducible, and 4x cheaper than
  numpy's normals), then rounded and clipped to uint8.
"""

from __future__ import annotations

import contextlib

import cv2
import mujoco
import numpy as np

from sim_robot import names as N
from sim_robot.scene import LIGHT_SPOT_GEOM_GROUP, LIGHT_SPOT_HIDDEN_BELOW_Z_M, SceneConfig

SIGMA_LEVELS_PX: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
"""Quantised Gaussian blur levels (pixels); blur beyond the last level is clamped."""
DEPTH_DILATE_PX = 5
"""Window (pixels) of the nearest-surface filter applied to the depth before defocus."""
SPOT_SUBSAMPLES = 8
"""Ray samples per pixel and axis for the light-spot coverage."""
SPOT_GREY = 255.0
"""Grey level of a pixel fully covered by the light spot (saturated, like a bright LED)."""


class StereoRenderer:
    """Offscreen renderer for the two stereo cameras and the overhead colour camera.

    One instance owns an EGL context and must be used from one thread at a time.
    """

    def __init__(self, model: mujoco.MjModel, cfg: SceneConfig | None = None) -> None:
        self.model = model
        self.cfg = cfg or SceneConfig()
        self._cam_ids = {
            name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            for name in (N.CAM_LEFT, N.CAM_RIGHT, N.CAM_OVERHEAD)
        }
        for name, cid in self._cam_ids.items():
            if cid < 0:
                raise KeyError(f"model has no camera {name!r}")
        self._size = {
            name: (int(model.cam_resolution[cid][0]), int(model.cam_resolution[cid][1]))
            for name, cid in self._cam_ids.items()
        }
        max_w = max(w for w, _ in self._size.values())
        max_h = max(h for _, h in self._size.values())
        if max_w > model.vis.global_.offwidth or max_h > model.vis.global_.offheight:
            raise ValueError("offscreen buffer smaller than a camera resolution")
        self._spot_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, N.LIGHT_SPOT_GEOM)
        self._gl: mujoco.GLContext | None = mujoco.GLContext(max_w, max_h)
        self._gl.make_current()
        self._ctx: mujoco.MjrContext | None = mujoco.MjrContext(
            model, mujoco.mjtFontScale.mjFONTSCALE_150.value
        )
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._opt_all = mujoco.MjvOption()
        self._opt_nospot = mujoco.MjvOption()
        self._opt_all.geomgroup[LIGHT_SPOT_GEOM_GROUP] = 1  # groups 3-5 are off by default
        self._opt_nospot.geomgroup[LIGHT_SPOT_GEOM_GROUP] = 0
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rgb: dict[str, np.ndarray] = {}
        self._zbuf: dict[str, np.ndarray] = {}
        for name, (w, h) in self._size.items():
            self._rgb[name] = np.empty((h, w, 3), dtype=np.uint8)
            self._zbuf[name] = np.empty((h, w), dtype=np.float32)
        self._dilate_kernel = np.ones((DEPTH_DILATE_PX, DEPTH_DILATE_PX), np.uint8)
        self._noise = np.empty((1, 1), np.float32)
        k = SPOT_SUBSAMPLES
        self._sub = (np.arange(k, dtype=float) + 0.5) / k - 0.5

    # --- camera model (the renderer's own; sim_robot.truth is for evaluation) -------------

    def _intrinsics(self, cid: int) -> tuple[float, float, float, float]:
        m = self.model
        w, h = (int(v) for v in m.cam_resolution[cid])
        sw, sh = (float(v) for v in m.cam_sensorsize[cid])
        f_x, f_y, p_x, p_y = (float(v) for v in m.cam_intrinsic[cid])
        return (
            f_x / sw * w,
            f_y / sh * h,
            (w - 1) / 2.0 - w * p_x / sw,
            (h - 1) / 2.0 - h * p_y / sh,
        )

    def _near_far(self) -> tuple[float, float]:
        extent = float(self.model.stat.extent)
        near = float(np.float32(self.model.vis.map.znear * extent))
        far = float(np.float32(self.model.vis.map.zfar * extent))
        return near, far

    # --- low level ----------------------------------------------------------------------

    def _render(self, data: mujoco.MjData, cam: str, depth: bool, spot: bool) -> None:
        """Render camera ``cam`` into self._rgb[cam] (and self._zbuf[cam]), top row first."""
        if self._gl is None or self._ctx is None:
            raise RuntimeError("renderer is closed")
        self._gl.make_current()
        self._cam.fixedcamid = self._cam_ids[cam]
        mujoco.mjv_updateScene(
            self.model,
            data,
            self._opt_all if spot else self._opt_nospot,
            None,
            self._cam,
            mujoco.mjtCatBit.mjCAT_ALL.value,
            self._scene,
        )
        w, h = self._size[cam]
        rect = mujoco.MjrRect(0, 0, w, h)
        mujoco.mjr_render(rect, self._scene, self._ctx)
        rgb = self._rgb[cam]
        zb = self._zbuf[cam] if depth else None
        mujoco.mjr_readPixels(rgb, zb, rect, self._ctx)
        rgb[:] = rgb[::-1]
        if zb is not None:
            zb[:] = zb[::-1]

    def _zbuf_to_metres(self, zb: np.ndarray) -> np.ndarray:
        # reversed Z: z = 1 at the near plane, 0 at the far plane; 1/D is affine in z.
        near, far = self._near_far()
        z = zb.astype(np.float64)
        return (far * near / (z * (far - near) + near)).astype(np.float32)

    def _spot_visible(self, data: mujoco.MjData) -> bool:
        if self._spot_geom < 0:
            return False
        return float(data.geom_xpos[self._spot_geom][2]) >= LIGHT_SPOT_HIDDEN_BELOW_Z_M

    def _composite_spot(
        self, img: np.ndarray, zb: np.ndarray, data: mujoco.MjData, cam: str
    ) -> None:
        """Paint the light spot into img (float32, in place) with exact pixel coverage."""
        cid = self._cam_ids[cam]
        h, w = img.shape
        fx, fy, cx, cy = self._intrinsics(cid)
        R_mj = np.asarray(data.cam_xmat[cid], dtype=float).reshape(3, 3)
        rel = np.asarray(data.geom_xpos[self._spot_geom], dtype=float) - data.cam_xpos[cid]
        s = R_mj.T @ rel
        s = np.array([s[0], -s[1], -s[2]])  # OpenCV camera frame (x right, y down, z fwd)
        radius = float(self.model.geom_size[self._spot_geom][0])
        if s[2] <= radius:
            return
        u0 = fx * s[0] / s[2] + cx
        v0 = fy * s[1] / s[2] + cy
        r_px = max(fx, fy) * radius / (s[2] - radius) + 2.0
        x0, x1 = int(np.floor(u0 - r_px)), int(np.ceil(u0 + r_px)) + 1
        y0, y1 = int(np.floor(v0 - r_px)), int(np.ceil(v0 + r_px)) + 1
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, w), min(y1, h)
        if x0 >= x1 or y0 >= y1:
            return
        # sub-pixel ray samples: (ny, nx, k, k)
        us = np.arange(x0, x1, dtype=float)[:, None] + self._sub[None, :]
        vs = np.arange(y0, y1, dtype=float)[:, None] + self._sub[None, :]
        dx = ((us - cx) / fx)[None, :, None, :]  # (1, nx, 1, k)
        dy = ((vs - cy) / fy)[:, None, :, None]  # (ny, 1, k, 1)
        # distance^2 of the sphere centre from the ray through (dx, dy, 1)
        dot = s[0] * dx + s[1] * dy + s[2]
        n2 = dx * dx + dy * dy + 1.0
        dist2 = float(s @ s) - dot * dot / n2
        hit = (dist2 < radius * radius) & (dot > 0.0)
        cov = hit.mean(axis=(2, 3))  # (ny, nx)
        if not cov.any():
            return
        # occlusion by the scene (depth buffer has no spot): compare z-depths
        near, far = self._near_far()
        z_front = s[2] - radius
        zwin = zb[y0:y1, x0:x1]
        scene_d = far * near / (zwin.astype(np.float64) * (far - near) + near)
        cov = np.where(scene_d > z_front, cov, 0.0).astype(np.float32)
        win = img[y0:y1, x0:x1]
        win += cov * (np.float32(SPOT_GREY) - win)
        # the spot's own depth drives the defocus of the pixels it covers
        z_spot = np.float32((far * near / s[2] - near) / (far - near))
        zwin[cov > 0.5] = z_spot

    # --- public API ---------------------------------------------------------------------

    def render_depth(self, data: mujoco.MjData, cam: str) -> np.ndarray:
        """Z-depth image (H, W) float32 in metres (along the optical axis, not ray length).

        Background (sky) pixels are at the far plane (``zfar * extent`` = 60 m). Includes
        the light spot sphere when visible.
        """
        self._render(data, cam, depth=True, spot=True)
        return self._zbuf_to_metres(self._zbuf[cam])

    def render_rgb(self, data: mujoco.MjData, cam: str) -> np.ndarray:
        """Pinhole OpenGL RGB image (H, W, 3) uint8 of any camera of the model (a copy)."""
        self._render(data, cam, depth=False, spot=True)
        return self._rgb[cam].copy()

    def render_overhead(self, data: mujoco.MjData) -> np.ndarray:
        """Overhead colour camera image (H, W, 3) uint8 RGB, row 0 = top."""
        return self.render_rgb(data, N.CAM_OVERHEAD)

    def render_mono(
        self,
        data: mujoco.MjData,
        cam: str,
        focus_m: float | None,
        noise_sigma: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """One monochrome uint8 (H, W) image; ``focus_m=None`` gives a pinhole (no blur)."""
        spot = self._spot_visible(data)
        self._render(data, cam, depth=focus_m is not None or spot, spot=False)
        gray = cv2.cvtColor(self._rgb[cam], cv2.COLOR_RGB2GRAY)
        if focus_m is None and noise_sigma <= 0.0 and not spot:
            return gray
        img = gray.astype(np.float32)
        zb = self._zbuf[cam]
        if spot:
            self._composite_spot(img, zb, data, cam)
        if focus_m is not None:
            img = self._defocus(img, zb, cam, float(focus_m))
        if noise_sigma > 0.0:
            # OpenCV's generator is ~4x faster than numpy's for 300k normals; it is seeded
            # from the caller's Generator, so a seeded Generator gives reproducible noise.
            gen = rng if rng is not None else np.random.default_rng()
            noise = self._noise
            if noise.shape != img.shape:
                noise = self._noise = np.empty_like(img)
            cv2.setRNGSeed(int(gen.integers(0, 2**31 - 1)))
            cv2.randn(noise, np.zeros(1), np.array([float(noise_sigma)]))
            img += noise
        img += np.float32(0.5)
        np.clip(img, 0.0, 255.0, out=img)
        return img.astype(np.uint8)

    def render_stereo(
        self,
        data: mujoco.MjData,
        focus_m: tuple[float, float] | None,
        noise_sigma: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) monochrome uint8 (H, W) images, defocused for the focus distances.

        ``focus_m`` = (left, right) focus distances in metres (object distance S of the thin
        lens, measured along the optical axis); None renders sharp pinhole images.
        ``noise_sigma`` is the standard deviation of additive Gaussian noise in grey levels.
        """
        fl, fr = (None, None) if focus_m is None else focus_m
        left = self.render_mono(data, N.CAM_LEFT, fl, noise_sigma, rng)
        right = self.render_mono(data, N.CAM_RIGHT, fr, noise_sigma, rng)
        return left, right

    def blur_sigma_px(self, cam: str, depth_m: np.ndarray, focus_m: float) -> np.ndarray:
        """Gaussian blur sigma (pixels) the defocus model gives to depths (metres)."""
        f, pitch = self._lens(cam)
        s = max(float(focus_m), 1.001 * f)
        aperture = f / float(self.cfg.f_number)
        d = np.asarray(depth_m, dtype=float)
        coc = aperture * f * np.abs(d - s) / (d * (s - f))
        return 0.25 * coc / pitch

    # --- defocus ------------------------------------------------------------------------

    def _lens(self, cam: str) -> tuple[float, float]:
        cid = self._cam_ids[cam]
        f = float(self.model.cam_intrinsic[cid][0])
        pitch = float(self.model.cam_sensorsize[cid][0]) / float(self.model.cam_resolution[cid][0])
        return f, pitch

    def _defocus(self, img: np.ndarray, zb: np.ndarray, cam: str, focus_m: float) -> np.ndarray:
        f, pitch = self._lens(cam)
        s = max(focus_m, 1.001 * f)
        aperture = f / float(self.cfg.f_number)
        # sigma = k |1 - S/D| with k = A f / ((S - f) pitch) / 4 and 1/D = a z + b.
        k = 0.25 * aperture * f / ((s - f) * pitch)
        near, far = self._near_far()
        a = 1.0 / near - 1.0 / far
        b = 1.0 / far
        znear = cv2.dilate(zb, self._dilate_kernel)  # nearest surface (reversed Z: max)
        var = znear * np.float32(-k * s * a) + np.float32(k * (1.0 - s * b))
        np.multiply(var, var, out=var)  # sigma^2 (abs not needed)
        vmax = float(var.max())
        out = img.copy()
        prev = img
        levels = SIGMA_LEVELS_PX
        for i in range(1, len(levels)):
            v0 = levels[i - 1] ** 2
            if v0 >= vmax:
                break
            v1 = levels[i] ** 2
            blurred = cv2.GaussianBlur(img, (0, 0), levels[i])
            w = (var - np.float32(v0)) * np.float32(1.0 / (v1 - v0))
            np.clip(w, 0.0, 1.0, out=w)
            out += w * (blurred - prev)
            prev = blurred
        return out

    # --- lifetime -----------------------------------------------------------------------

    def close(self) -> None:
        """Free the GL resources (also done at garbage collection)."""
        if self._ctx is not None and self._gl is not None:
            self._gl.make_current()
            self._ctx.free()
        self._ctx = None
        if self._gl is not None:
            self._gl.free()
        self._gl = None

    def __enter__(self) -> StereoRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()
