// Number texts of the scope (numbers.js' rule, an exponent outside 1e-3 .. 1e4): the
// readouts (cursors, SVG) with five significant digits, the axis ticks with four.
import { significant } from '../numbers.js';

export const fmtValue = (v) => significant(v, 5, 3, 1e4);
export const fmtTick = (v) => significant(v, 4, 1, 1e4);
