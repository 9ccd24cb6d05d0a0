// pdg_pin: one clock for several meshcat viewers (report.html).
//
// Each viewer holds one run's animation, loaded paused. This clock plays them together:
// every animation frame it seeks all of them to the same time (meshcat's
// viewer.animator.seek), and one button and one slider play, pause and scrub them all.
// The page opens playing from the start; "#t=1.5" in the address opens it paused at
// t = 1.5 s of the runs.
"use strict";

function pdgTimeline(viewers, options) {
  const { duration, speed, t0, button, slider, label } = options;
  for (const v of viewers) {  // schedule the actions, clocks stopped: seek drives them
    v.animator.play();
    v.animator.pause();
  }
  let t = 0;
  let playing = false;
  let last = null;
  const show = (time) => {
    t = Math.min(Math.max(time, 0), duration);
    for (const v of viewers) v.animator.seek(t);
    slider.value = String(t);
    label.textContent = "t = " + (t0 + t * speed).toFixed(2) + " s";
  };
  const tick = (now) => {
    if (!playing) return;
    if (last !== null) show(t + (now - last) / 1000);
    last = now;
    if (t >= duration) setPlaying(false);
    else requestAnimationFrame(tick);
  };
  const setPlaying = (on) => {
    playing = on;
    last = null;
    button.textContent = on ? "pause" : "play";
    if (on) {
      if (t >= duration) show(0);
      requestAnimationFrame(tick);
    }
  };
  slider.min = "0";
  slider.max = String(duration);
  slider.step = "any";
  button.addEventListener("click", () => setPlaying(!playing));
  slider.addEventListener("input", () => { setPlaying(false); show(parseFloat(slider.value)); });
  const asked = /(?:^#|&)t=([0-9.eE+-]+)/.exec(location.hash);
  if (asked) {
    show((parseFloat(asked[1]) - t0) / speed);
  } else {
    show(0);
    setPlaying(true);
  }
}
