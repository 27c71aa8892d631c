// Number texts of the scope (cursor readouts, SVG ticks): four significant digits, an
// exponent outside 1e-3 .. 1e4.
export function fmtValue(v) {
  if (v == null || !Number.isFinite(v)) return '';
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e4 || a < 1e-3) return v.toExponential(3);
  return String(Number(v.toPrecision(5)));
}
