// Strict decimal numbers, for every number field of the dashboard: an optional sign, digits
// with an optional '.', an optional exponent. No hex (0x10), binary (0b1), 'Infinity', digit
// grouping or decimal comma, which Number() accepts or half-accepts.
export const NUM = String.raw`[+-]?(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?`;
// The same without the sign (the imaginary part after "re + ").
export const UNUM = String.raw`(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?`;
export const DECIMAL = new RegExp(`^${NUM}$`, 'i');

// The value of a decimal text, NaN for anything else (also for a value out of double's range).
export function decimal(s) {
  const t = String(s).trim();
  if (!DECIMAL.test(t)) return NaN;
  const v = Number(t);
  return Number.isFinite(v) ? v : NaN;
}
