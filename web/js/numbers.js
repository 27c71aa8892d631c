// Strict decimal numbers, for every number field of the dashboard: an optional sign, digits
// with an optional '.', an optional exponent. No hex (0x10), binary (0b1), 'Infinity', digit
// grouping or decimal comma, which Number() accepts or half-accepts.
export const NUM = String.raw`[+-]?(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?`;
// The same without the sign (the imaginary part after "re + ").
export const UNUM = String.raw`(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?`;
export const DECIMAL = new RegExp(`^${NUM}$`, 'i');

// v to `digits` significant digits, written with an exponent (expDigits after the point) at
// |v| >= expAt and below 1e-3; '' for anything that is not a finite number. The one rule behind
// the page's number texts (state.js fmt, the scope's ticks and readouts).
export function significant(v, digits, expDigits, expAt) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return '';
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= expAt || a < 1e-3) return v.toExponential(expDigits);
  return String(Number(v.toPrecision(digits)));
}

// The value of a decimal text, NaN for anything else (also for a value out of double's range).
export function decimal(s) {
  const t = String(s).trim();
  if (!DECIMAL.test(t)) return NaN;
  const v = Number(t);
  return Number.isFinite(v) ? v : NaN;
}
