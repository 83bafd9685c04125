// The vision lock on the pad, one definition for every view that shows it (HUD, status chip):
// how many vision methods gave a fix within the last FRESH_S seconds.

const FRESH_S = 0.5;

/** ``{fresh, total, locked, text}`` from a telemetry snapshot, e.g. text "LOCK 3/3" or "NONE". */
export function padLock(state) {
  const methods = Object.values((state && state.vision) || {});
  const fresh = methods.filter((pose) => pose.age_s < FRESH_S).length;
  return { fresh, total: methods.length, locked: fresh > 0, text: fresh ? `LOCK ${fresh}/${methods.length}` : "NONE" };
}
