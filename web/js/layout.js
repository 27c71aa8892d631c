// Page layout that the stylesheets cannot do alone (web/css/design.css, "layout"): the
// heights of the design column's pinned Result section and of the design error, as
// --result-h and --error-h on .column-left, so the Design row sits just above them.
// Loaded from index.html; touches no panel's content.
const column = document.querySelector('.column-left');

function outerHeight(node) {
  if (!node || !node.isConnected) return 0;
  const cs = getComputedStyle(node);
  if (cs.display === 'none') return 0;
  return node.getBoundingClientRect().height + parseFloat(cs.marginTop) + parseFloat(cs.marginBottom);
}

function watch() {
  const result = document.getElementById('dp-result');
  const error = document.getElementById('design-error');
  if (!column || !result || !error) return false;
  const update = () => {
    column.style.setProperty('--result-h', `${Math.ceil(outerHeight(result))}px`);
    column.style.setProperty('--error-h', `${Math.ceil(outerHeight(error))}px`);
  };
  const sizes = new ResizeObserver(update);
  sizes.observe(result);
  sizes.observe(error);
  // An error's text appearing or going (display: none when empty) resizes it from or to 0.
  new MutationObserver(update).observe(error, { childList: true, characterData: true, subtree: true });
  update();
  return true;
}

if (column && !watch()) {
  const wait = new MutationObserver(() => { if (watch()) wait.disconnect(); });
  wait.observe(column, { childList: true, subtree: true });
}
