"""Headless rendering of the cell: the monochrome stereo pair as a camera sees it, overhead RGB.

The stereo pipeline, per image (each step only where the config or the call asks for it):

1. One OpenGL render reads colour AND depth in the same ``mjr_readPixels`` call (reversed-Z
   float depth, ``mjDEPTH_ZEROFAR``), with MSAA (``cfg.render_samples``), shadows, textures
   as the model has them; with lens distortion the frustum is widened by a margin of a few
   pixels on each side. Images are flipped so that row 0 is the top (OpenGL reads
   bottom-up). Monochrome = ITU-R 601 luminance of the rendered RGB.
2. The light level (the world's dimmer, a mocap body: :mod:`sim_robot.scene.objects`)
   scales the grey values: a camera with a fixed exposure sees the scene proportionally
   darker or brighter, and saturates.
3. The light spot is composited with its exact pixel coverage (:mod:`.spot`).
4. Thin-lens defocus from the depth buffer and the focus distance (:mod:`.defocus`).
5. Radial lens distortion by remapping (:mod:`.distortion`).
6. Sensor noise: additive Gaussian of ``noise_sigma`` grey levels (idealised), or shot +
   read noise in electrons (``cfg.sensor``), then rounding to 8 bits (:mod:`.sensor`).

Focal length (zoom), principal point, pixel pitch and camera pose are read from the model and
data at every call, so :meth:`sim_robot.physics.CellPhysics.set_optics` acts on rendering,
defocus and :mod:`sim_robot.truth` alike. ``render_rgb`` and ``render_depth`` give the plain
pinhole OpenGL images (with the light level applied to ``render_rgb``).
"""

from __future__ import annotations

import contextlib

import cv2
import mujoco
import numpy as np

from sim_robot import names as N
from sim_robot.render.defocus import blur_sigma_px, defocus
from sim_robot.render.distortion import Distorter
from sim_robot.render.sensor import SensorNoise, quantise
from sim_robot.render.spot import composite_spot
from sim_robot.scene import LIGHT_SPOT_GEOM_GROUP, LIGHT_SPOT_HIDDEN_BELOW_Z_M, SceneConfig
from sim_robot.scene.realism import lens_margin_px

Intrinsics = tuple[float, float, float, float]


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
        self._buf_w = int(model.vis.global_.offwidth)
        self._buf_h = int(model.vis.global_.offheight)
        if max(w for w, _ in self._size.values()) > self._buf_w or max(
            h for _, h in self._size.values()
        ) > self._buf_h:
            raise ValueError("offscreen buffer smaller than a camera resolution")
        self._spot_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, N.LIGHT_SPOT_GEOM)
        level_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, N.LIGHT_LEVEL)
        self._level_mocap = int(model.body_mocapid[level_body]) if level_body >= 0 else -1
        self._gl: mujoco.GLContext | None = mujoco.GLContext(self._buf_w, self._buf_h)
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
        self._bufs: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._sensor = SensorNoise()
        self._distort = {name: Distorter() for name in N.STEREO_CAMERAS}

    # --- camera model (the renderer's own; sim_robot.truth is for evaluation) -------------

    def intrinsics(self, cam: str) -> Intrinsics:
        """(fx, fy, cx, cy) in pixels of the pinhole image of camera ``cam``."""
        m = self.model
        cid = self._cam_ids[cam]
        w, h = (int(v) for v in m.cam_resolution[cid])
        sw, sh = (float(v) for v in m.cam_sensorsize[cid])
        f_x, f_y, p_x, p_y = (float(v) for v in m.cam_intrinsic[cid])
        return (
            f_x / sw * w,
            f_y / sh * h,
            (w - 1) / 2.0 - w * p_x / sw,
            (h - 1) / 2.0 - h * p_y / sh,
        )

    def margin_px(self, cam: str) -> int:
        """Pixels rendered beyond each side of the image for the lens distortion (0: none)."""
        k1 = self.cfg.distortion_k1
        if k1 == 0.0 or cam not in N.STEREO_CAMERAS:
            return 0
        w, h = self._size[cam]
        m = lens_margin_px(k1, self.intrinsics(cam)[0], w, h)
        return min(m, (self._buf_w - w) // 2, (self._buf_h - h) // 2)

    def _near_far(self) -> tuple[float, float]:
        extent = float(self.model.stat.extent)
        near = float(np.float32(self.model.vis.map.znear * extent))
        far = float(np.float32(self.model.vis.map.zfar * extent))
        return near, far

    def light_level(self, data: mujoco.MjData) -> float:
        """The lamps' brightness relative to nominal (the light-level mocap body's x)."""
        if self._level_mocap < 0:
            return 1.0
        return max(float(data.mocap_pos[self._level_mocap][0]), 0.0)

    # --- low level ----------------------------------------------------------------------

    def _buffers(self, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
        if (w, h) not in self._bufs:
            self._bufs[(w, h)] = (np.empty((h, w, 3), np.uint8), np.empty((h, w), np.float32))
        return self._bufs[(w, h)]

    def _render(
        self, data: mujoco.MjData, cam: str, depth: bool, spot: bool, margin: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Render camera ``cam`` (widened by ``margin`` px on each side) into (rgb, zbuf)
        buffers, top row first; zbuf is only filled when ``depth``."""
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
        if margin:
            for glcam in self._scene.camera:
                # the frustum spans the sensor at the near plane: widen it by whole pixels
                px_w = 2.0 * glcam.frustum_width / w
                px_h = (glcam.frustum_top - glcam.frustum_bottom) / h
                glcam.frustum_width += margin * px_w
                glcam.frustum_bottom -= margin * px_h
                glcam.frustum_top += margin * px_h
            w, h = w + 2 * margin, h + 2 * margin
        rect = mujoco.MjrRect(0, 0, w, h)
        mujoco.mjr_render(rect, self._scene, self._ctx)
        rgb, zb = self._buffers(w, h)
        mujoco.mjr_readPixels(rgb, zb if depth else None, rect, self._ctx)
        rgb[:] = rgb[::-1]
        if depth:
            zb[:] = zb[::-1]
        return rgb, zb

    def _zbuf_to_metres(self, zb: np.ndarray) -> np.ndarray:
        # reversed Z: z = 1 at the near plane, 0 at the far plane; 1/D is affine in z.
        near, far = self._near_far()
        z = zb.astype(np.float64)
        return (far * near / (z * (far - near) + near)).astype(np.float32)

    def _spot_visible(self, data: mujoco.MjData) -> bool:
        if self._spot_geom < 0:
            return False
        return float(data.geom_xpos[self._spot_geom][2]) >= LIGHT_SPOT_HIDDEN_BELOW_Z_M

    # --- public API ---------------------------------------------------------------------

    def render_depth(self, data: mujoco.MjData, cam: str) -> np.ndarray:
        """Pinhole z-depth image (H, W) float32 in metres (along the optical axis).

        Background (sky) pixels are at the far plane (``zfar * extent`` = 60 m). Includes
        the light spot sphere when visible.
        """
        _, zb = self._render(data, cam, depth=True, spot=True)
        return self._zbuf_to_metres(zb)

    def render_rgb(self, data: mujoco.MjData, cam: str) -> np.ndarray:
        """Pinhole OpenGL RGB image (H, W, 3) uint8 of any camera of the model (a copy),
        scaled by the light level."""
        rgb, _ = self._render(data, cam, depth=False, spot=True)
        level = self.light_level(data)
        if level != 1.0:
            return cv2.convertScaleAbs(rgb, alpha=level)  # type: ignore[no-any-return]
        return rgb.copy()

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
        """One monochrome uint8 (H, W) image as the camera sees it (module docstring).

        ``focus_m=None`` gives no defocus; ``noise_sigma`` is the additive Gaussian noise in
        grey levels, unused when the config has a sensor model (which always adds its own).
        """
        cfg = self.cfg
        spot = self._spot_visible(data)
        margin = self.margin_px(cam)
        level = self.light_level(data)
        rgb, zb = self._render(data, cam, depth=focus_m is not None or spot, spot=False,
                               margin=margin)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        noisy = cfg.sensor is not None or noise_sigma > 0.0
        if focus_m is None and not noisy and not spot and not margin and level == 1.0:
            return gray
        img = gray.astype(np.float32)
        if level != 1.0:
            img *= np.float32(level)
        fx, fy, cx, cy = self.intrinsics(cam)
        pinhole = (fx, fy, cx + margin, cy + margin)
        if spot:
            composite_spot(img, zb, self.model, data, self._cam_ids[cam], self._spot_geom,
                           pinhole, self._near_far())
        if focus_m is not None:
            f, pitch = self._lens(cam)
            img = defocus(img, zb, float(focus_m), f, pitch, cfg.f_number, self._near_far())
        if margin:
            img = self._distort[cam].apply(img, cfg.distortion_k1, (fx, fy, cx, cy),
                                           self._size[cam], margin)
        if cfg.sensor is not None:
            self._sensor.electrons(img, cfg.sensor, rng)
        elif noise_sigma > 0.0:
            self._sensor.gaussian(img, float(noise_sigma), rng)
        return quantise(img)

    def render_stereo(
        self,
        data: mujoco.MjData,
        focus_m: tuple[float, float] | None,
        noise_sigma: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) monochrome uint8 (H, W) images, defocused for the focus distances.

        ``focus_m`` = (left, right) focus distances in metres (object distance S of the thin
        lens, measured along the optical axis); None renders without defocus.
        ``noise_sigma`` is the standard deviation of additive Gaussian noise in grey levels
        (see :meth:`render_mono`).
        """
        fl, fr = (None, None) if focus_m is None else focus_m
        left = self.render_mono(data, N.CAM_LEFT, fl, noise_sigma, rng)
        right = self.render_mono(data, N.CAM_RIGHT, fr, noise_sigma, rng)
        return left, right

    def blur_sigma_px(self, cam: str, depth_m: np.ndarray, focus_m: float) -> np.ndarray:
        """Gaussian blur sigma (pixels) the defocus model gives to depths (metres)."""
        f, pitch = self._lens(cam)
        return blur_sigma_px(depth_m, focus_m, f, pitch, self.cfg.f_number)

    def _lens(self, cam: str) -> tuple[float, float]:
        cid = self._cam_ids[cam]
        f = float(self.model.cam_intrinsic[cid][0])
        pitch = float(self.model.cam_sensorsize[cid][0]) / float(self.model.cam_resolution[cid][0])
        return f, pitch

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
