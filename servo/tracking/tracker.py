"""The detect-match-update-predict loop of [004 §4] [004 Fig. 3], with recovery.

:class:`CueTracker` implements ``servo.interfaces.Tracker2D``. Per frame: the
alpha-beta filter predicts the target's image position; the window of
attention is placed there, sized from the target and its speed; every cue
responds inside it; the weighting scheme weighs them; response fusion (RF),
action fusion (AF) or a single cue gives the measurement; the filter
updates.

The cues: the paper's four (colour, motion, SSD, intensity variation) and, by default,
a correlation filter on gradient-orientation features (:mod:`servo.tracking.correlation`;
``correlation=False`` gives the paper's cues alone, whose size estimate is the spread of
the colour response). The filter approves of a small lobe about its peak and weighs as
much as the other four together, so the winners lie in its lobe where the others agree
with it; its scale filter gives the target's size.

Loss [004 §4.4.1]: when the target's colour all but vanishes from the window for a few
frames (it left the field of view, or is occluded), or what is there no longer has the
target's colour mix (a same-coloured object in front of it or left behind when it moved
away), the track is LOST. With the correlation filter, its flat response is a weak frame
too, and while it is sure of the target only a colour mix far from the target's is (the
colour's support and likeness alone would declare losses under the light changes of real
video). Recovery (:mod:`servo.tracking.recovery`): the filter's response over the whole
image, then the colour selector's blobs verified against the first appearance; once the
target is found again the track is REACQUIRED there.
"""

from __future__ import annotations

import cv2
import numpy as np

from servo.errors import ConfigError
from servo.interfaces import CameraFrame, Detection, Track2D, TrackStatus
from servo.tracking.correlation import LEARN_CONFIDENCE, TRUST_CONFIDENCE, CorrelationCue
from servo.tracking.cues import (
    TEMPLATE_UPDATE_FRAMES,
    ColourCue,
    MotionCue,
    SsdCue,
    VariationCue,
    cell_table,
    fill_gaps,
)
from servo.tracking.filter import AlphaBetaFilter
from servo.tracking.recovery import REACQUIRE_COLOUR, LossRecovery
from servo.tracking.voting import (
    PAPER_BINS,
    ActionBins,
    action_fusion,
    response_fusion,
)
from servo.tracking.weighting import WEIGHTINGS, TextureWeighting
from servo.tracking.window import ATTENTION_MARGIN, Window

METHODS = ("RF", "AF", "colour", "motion", "ssd", "correlation")
LOST_SUPPORT = 0.15  # colour support below this share of the initial one ...
LOST_FRAMES = 3  # ... for this many frames: LOST
LOST_APPEARANCE = 0.3  # likeness below which the estimate is weak support ...
LOST_COLOUR = REACQUIRE_COLOUR  # ... as is a colour likeness below this, against the
# colour reference: the first appearance's histogram, renewed on the SSD template's cycle
# (TEMPLATE_UPDATE_FRAMES tracked frames) while the new one is this like the old
COLOUR_RENEW_LIKENESS = 0.75
COLOUR_FILL = 0.5  # response fusion closes gaps in the colour approval under this x size
RENEW_COLOUR = 0.8  # the SSD template is renewed only when the target's colour fills the
# new patch this well (share of its first appearance's); occluded patches measure <= 0.72
LOST_COLOUR_SURE = 0.5  # with the correlation filter sure of the target, only a colour
# likeness below this is weak (a same print in another colour mix falls under it: the
# look-alike test; LOST_COLOUR's 0.65 declared losses under the light changes of OTB video)
APPROVAL = 127.5  # response above which a cue approves of a pixel (response fusion)


_CELL16 = cell_table(16)  # the histogram's cells, as the colour cue's table


def chroma_histogram(rgb: np.ndarray) -> np.ndarray:
    """Normalised 16 x 16 histogram (float32) of the chromatic coordinates (r, g)."""
    r = rgb[..., 0].astype(np.intp).ravel()
    g = rgb[..., 1].astype(np.intp).ravel()
    s = r + g + rgb[..., 2].ravel()
    cells = _CELL16[r * 766 + s] * 16 + _CELL16[g * 766 + s]
    hist = np.bincount(cells, minlength=256).astype(np.float32)
    return hist.reshape(16, 16) / max(hist.sum(), 1.0)


class CueTracker(LossRecovery):
    """Voting-based 2-D tracker.

    Args:
        method: ``RF`` (response fusion), ``AF`` (action fusion), or a single
            cue: ``colour``, ``motion``, ``ssd`` (the paper's baselines).
        weighting: ``texture`` (default), ``uniform``, ``one_step``, ``history``.
        sigma_a, sigma_z: alpha-beta filter noise [px/frame^2], [px].
        recover: search the image for the target after a loss.
        action_bins: the direction and speed bins of action fusion (default the
            paper's 8 directions and 20 speeds of 0.5 px).
        colour_fill: response fusion only: close the gaps in the colour cue's approval
            shorter than this fraction of the target's size (:func:`fill_gaps`: a label
            between two coloured bands; default 0.5); 0 leaves the approval as [004 eq. 14]
            gives it.
        correlation: the correlation-filter cue (:mod:`servo.tracking.correlation`) votes
            beside the paper's four in RF and AF, its scale filter gives the target's size
            and its confidence joins the loss test (default True; False: the paper's cues
            alone, as in [004 Tables 1-2]).
        size_from: where the reported window's size comes from with the filter:
            ``correlation`` (its scale filter: follows the first box, loose or not) or
            ``colour`` (the spread of the colour response, as the paper's cues alone: the
            target's own extent, which the fetch mission reads its distance from).
    """

    def __init__(
        self,
        method: str = "RF",
        weighting: str = "texture",
        sigma_a: float = 1.5,
        sigma_z: float = 2.0,
        recover: bool = True,
        action_bins: ActionBins = PAPER_BINS,
        colour_fill: float = COLOUR_FILL,
        correlation: bool = True,
        size_from: str = "correlation",
    ) -> None:
        if method not in METHODS:
            raise ConfigError(f"unknown tracking method '{method}'; methods: {', '.join(METHODS)}")
        if weighting not in WEIGHTINGS:
            raise ConfigError(
                f"unknown weighting '{weighting}'; weightings: {', '.join(WEIGHTINGS)}"
            )
        self.method, self.weighting_name = method, weighting
        self.sigma_a, self.sigma_z, self.recover = sigma_a, sigma_z, recover
        self.action_bins = action_bins
        if not 0.0 <= colour_fill <= 1.0:
            raise ConfigError(
                f"colour_fill must lie in [0, 1] (a share of the target's size), got {colour_fill}"
            )
        self.colour_fill = colour_fill
        if size_from not in ("correlation", "colour"):
            raise ConfigError(f"size_from must be 'correlation' or 'colour', got {size_from!r}")
        self.size_from = size_from
        self.cues = [ColourCue(), MotionCue(), SsdCue(), VariationCue()]
        self.colour, self.ssd, self.variation = self.cues[0], self.cues[2], self.cues[3]
        self.correlation: CorrelationCue | None = None
        if method == "correlation" or (correlation and method in ("RF", "AF")):
            self.correlation = CorrelationCue()
            self.cues.append(self.correlation)
        self.names = [c.name for c in self.cues]
        self.filter: AlphaBetaFilter | None = None
        self.size = np.array([20.0, 20.0])
        self.prev_gray: np.ndarray | None = None
        self.status = TrackStatus.LOST
        self.attention: Window | None = None
        # response fusion's last approvals (one boolean (h, w) mask per cue, in self.names'
        # order) and the winning pixels over the window of attention: for monitoring
        self.approvals: list[np.ndarray] | None = None
        self.winners: np.ndarray | None = None
        # the last tracked frame's prediction and fused measurement (u, v) [px], or None
        self.predicted: np.ndarray | None = None
        self.measured: np.ndarray | None = None
        self._support0 = 1.0
        self._weak_frames = 0

    # ------------------------------------------------------------------ start
    def start(self, frame: CameraFrame, detection: Detection) -> Track2D:
        rgb = frame.image
        gray8 = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        gray = gray8.astype(np.float32)
        u0, v0, w, h = detection.window
        target = Window.around((u0 + w / 2, v0 + h / 2), (w, h), rgb.shape[1], rgb.shape[0])
        self.colour.train(rgb, target)
        self.ssd.train(rgb, target, gray)
        # the first appearance, for verification (SSD's template is renewed), in 8 bits:
        # normalised correlation of uint8 images runs a third faster in OpenCV
        self.template0 = gray8[target.slices].copy()
        self.hist0 = chroma_histogram(rgb[target.slices])
        self.hist_ref, self._ref_frames = self.hist0.copy(), 0
        self.variation.train(rgb, target, gray)
        if self.correlation is not None:
            self.correlation.train(rgb, target, gray)
        centre = np.array([(target.u0 + target.u1 - 1) / 2, (target.v0 + target.v1 - 1) / 2])
        self.size = np.array([target.shape[1], target.shape[0]], float)
        self.size0 = self.size.copy()
        self.filter = AlphaBetaFilter.from_noise(centre, self.sigma_a, self.sigma_z)
        weighting = WEIGHTINGS[self.weighting_name]
        self.weighting = (
            TextureWeighting(self.variation.textured)
            if weighting is TextureWeighting
            else weighting()
        )
        self._support0 = max(self._colour_support(rgb, target), 1e-3)
        self._weak_frames = 0
        self.prev_gray = gray
        self.status = TrackStatus.OK
        self.attention = target
        return self._result()

    def _colour_support(self, rgb: np.ndarray, window: Window) -> float:
        return float((self.colour.response_of(rgb[window.slices]) > 128).mean())

    def _result(self) -> Track2D:
        c, s = self.filter.position, self.size
        return Track2D(
            c.copy(),
            self.filter.velocity.copy(),
            (float(c[0] - s[0] / 2), float(c[1] - s[1] / 2), float(s[0]), float(s[1])),
            self.status,
        )

    # ----------------------------------------------------------------- update
    def update(self, frame: CameraFrame) -> Track2D:
        if self.filter is None:
            raise ConfigError("CueTracker.update() before start()")
        rgb = frame.image
        gray8 = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        gray = gray8.astype(np.float32)
        H, W = gray.shape
        try:
            if self.status is TrackStatus.LOST:
                if self.recover and self._recover(rgb, gray8):
                    self.status = TrackStatus.REACQUIRED
                return self._result()
            self.approvals = self.winners = self.predicted = self.measured = None
            predicted = self.filter.predict()
            self.predicted = predicted.copy()
            speed = float(np.linalg.norm(self.filter.velocity))
            self.attention = Window.around(
                predicted, self.size * ATTENTION_MARGIN + 2 * speed, W, H
            )
            self._colour_win = self.colour.response_of(rgb[self.attention.slices])
            z = self._measure(rgb, gray, predicted)
            self.measured = None if z is None else np.array(z, dtype=float)
            support = float((self._colour_win > 128).mean()) / self._support0
            # Weak: the target's colour has all but gone, or what is there does not look
            # like the target did (a same-coloured distractor): in pattern and colour
            # together, or in its colour mix alone (what would not pass as the target
            # when it is searched for after a loss, REACQUIRE_COLOUR); the colour
            # against the reference that follows the target's slow change (approach)
            ncc, colour_likeness = self._likeness(rgb, gray8, z, self.hist_ref)
            weak = (
                support < LOST_SUPPORT
                or 0.5 * (ncc + colour_likeness) < LOST_APPEARANCE
                or colour_likeness < LOST_COLOUR
            )
            colour_weak = weak
            if self.correlation is not None:
                # the filter's flat response makes a frame weak, as does a colour mix that
                # is not the target's (a look-alike: the filter sees mostly shape); the
                # colour's support and pattern likeness only while the filter is unsure
                confidence = self.correlation.confidence()
                weak = (
                    confidence < TRUST_CONFIDENCE
                    or colour_likeness < LOST_COLOUR_SURE
                    or (weak and confidence < LEARN_CONFIDENCE)
                )
            self._weak_frames = self._weak_frames + 1 if weak else 0
            if self._weak_frames >= LOST_FRAMES or not self._inside(predicted, W, H):
                self.status = TrackStatus.LOST
                return self._result()
            if z is not None:
                self.filter.update(z)
            self._renew_colour_reference(rgb, z, weak, colour_likeness)
            if self.correlation is not None:
                self.correlation.learn(rgb, None, corroborated=not colour_weak)
            if self.correlation is not None and self.size_from == "correlation":
                self.size = self.correlation.size.copy()
            else:
                self._update_size(rgb)
            if self.method in ("RF", "AF", "ssd"):  # the methods that use the SSD cue
                self._renew_template(rgb, gray, weak)
            self.status = TrackStatus.OK
            return self._result()
        finally:
            self.prev_gray = gray

    def _renew_template(self, rgb: np.ndarray, gray: np.ndarray, weak: bool) -> None:
        """The SSD template's 25-frame cycle [004 §4.2]: at its end, renew it at this frame's
        SSD peak while the track is OK (this frame not weak) and the target's colour
        fills the new patch as it did the first (not occluded), and if the SSD cue's own
        check (:meth:`SsdCue.renew`) passes; else keep it for another cycle."""
        if not self.ssd.cycle_ends() or weak or self.ssd.peak is None:
            return
        box = self.ssd.box_at(self.ssd.peak, gray.shape[1], gray.shape[0])
        if self._colour_support(rgb, box) / self._support0 >= RENEW_COLOUR:
            self.ssd.renew(gray, self.ssd.peak)

    def _renew_colour_reference(self, rgb: np.ndarray, z, weak: bool, likeness: float) -> None:
        """The colour reference's cycle: every TEMPLATE_UPDATE_FRAMES tracked frames, the
        histogram around this frame's measurement ``z`` replaces it while the track is not
        weak and that histogram is still COLOUR_RENEW_LIKENESS like it (``likeness``, from
        :meth:`_likeness`; the target seen nearer or under another light changes its mix
        slowly, a distractor at once)."""
        self._ref_frames += 1
        if self._ref_frames < TEMPLATE_UPDATE_FRAMES:
            return
        self._ref_frames = 0
        if not weak and likeness >= COLOUR_RENEW_LIKENESS:  # (-1 where none was measured)
            self.hist_ref = self._histogram_around(rgb, z, self._scaled_template0().shape)

    def _histogram_around(self, rgb: np.ndarray, z, shape: tuple[int, int]) -> np.ndarray:
        """The chromaticity histogram of the (h, w) = ``shape`` box centred on z (u, v)."""
        box = Window.around(z, (shape[1], shape[0]), rgb.shape[1], rgb.shape[0])
        return chroma_histogram(rgb[box.slices])

    def _likeness(
        self, rgb: np.ndarray, gray8: np.ndarray, z, reference: np.ndarray | None = None
    ) -> tuple[float, float]:
        """(pattern, colour) likeness of the image around z to the target's first
        appearance: the template's best normalised correlation nearby, in [-1, 1], and
        the colour-histogram similarity (1 - Bhattacharyya distance), in [0, 1], to
        ``reference`` (default the first appearance's histogram). gray8: the frame's
        grey image (H, W) uint8."""
        if z is None:
            return -1.0, -1.0
        template = self._scaled_template0()
        th, tw = template.shape
        area = Window.around(z, (tw + 8, th + 8), gray8.shape[1], gray8.shape[0])
        search = gray8[area.slices]
        if search.shape[0] < th or search.shape[1] < tw:
            return -1.0, -1.0
        ncc = float(cv2.matchTemplate(search, template, cv2.TM_CCOEFF_NORMED).max())
        hist = self._histogram_around(rgb, z, (th, tw))
        reference = self.hist0 if reference is None else reference
        similarity = 1.0 - cv2.compareHist(reference, hist, cv2.HISTCMP_BHATTACHARYYA)
        return ncc, similarity

    def _scaled_template0(self) -> np.ndarray:
        """The first appearance resized to the target's current size (approach, retreat)."""
        scale = float(np.sqrt(np.prod(self.size / self.size0)))
        if abs(scale - 1.0) < 0.1:
            return self.template0
        h, w = self.template0.shape
        size = (max(6, int(round(w * scale))), max(6, int(round(h * scale))))
        return cv2.resize(self.template0, size, interpolation=cv2.INTER_AREA)

    @staticmethod
    def _inside(p, W, H) -> bool:
        return -0.5 <= p[0] <= W - 0.5 and -0.5 <= p[1] <= H - 0.5

    def _measure(self, rgb, gray, predicted):
        win, vel = self.attention, self.filter.velocity
        if self.method == "ssd":
            self.ssd.peak, self.ssd.score = self.ssd.locate(gray, predicted, vel)
            return self.ssd.peak
        if self.method == "colour":
            return self.colour.estimate(self._colour_win, win)
        single = {"motion": self.cues[1], "correlation": self.correlation}.get(self.method)
        if single is not None:
            r = single.response(rgb, gray, self.prev_gray, win, predicted, vel)
            return single.estimate(r, win)
        # the colour cue's response on this window is already at hand (self._colour_win)
        responses = [
            self._colour_win
            if c is self.colour
            else c.response(rgb, gray, self.prev_gray, win, predicted, vel)
            for c in self.cues
        ]
        if self.method == "AF" or self.weighting.uses_estimates:
            estimates = [c.estimate(r, win) for c, r in zip(self.cues, responses, strict=True)]
        else:  # response fusion weighted by presets: the cues' own estimates are not needed
            estimates = [None] * len(self.cues)
        weights = self.weighting.weights(self.names, estimates, predicted)
        if self.method == "RF":
            # Approval: a cue approves of a pixel whose response is in its upper half.
            self.approvals = [r > APPROVAL for r in responses]
            if self.colour_fill > 0.0:  # self.cues[0] is the colour cue
                self.approvals[0] = fill_gaps(self.approvals[0], self.size, self.colour_fill)
            approvals = [a.astype(np.float32) for a in self.approvals]
            z, self.winners = response_fusion(approvals, weights, win)
            return z
        actions = [None if e is None else e - predicted for e in estimates]
        z, _, _ = action_fusion(actions, weights, predicted, self.action_bins)
        return z

    def _update_size(self, rgb: np.ndarray) -> None:
        """Follow scale changes: the target's extent from its colour response's spread."""
        r = self._colour_win
        mass = float(r.sum(dtype=np.float64))
        if mass < 255.0 * 20:
            return
        # second moments from the response's column and row sums (marginals)
        spreads = []
        for marginal in (r.sum(axis=0, dtype=np.float64), r.sum(axis=1, dtype=np.float64)):
            x = np.arange(len(marginal))
            mean = marginal @ x / mass
            spreads.append(np.sqrt(max(marginal @ (x - mean) ** 2 / mass, 0.0)))
        su, sv = spreads
        measured = np.sqrt(12.0) * np.array([su, sv])  # extent of a uniform blob
        measured = np.clip(measured, 0.7 * self.size, 1.3 * self.size)
        self.size = 0.8 * self.size + 0.2 * measured
