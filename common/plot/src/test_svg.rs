//! Checks every chart's tests make of a finished document.

/// A whole document with balanced text elements and no non-finite number in it.
pub(crate) fn assert_clean(svg: &str) {
    assert!(svg.starts_with("<svg"), "not an svg document");
    assert!(svg.trim_end().ends_with("</svg>"), "unterminated svg document");
    assert!(!svg.contains("NaN") && !svg.contains("inf"), "non-finite number in:\n{svg}");
    assert_eq!(svg.matches("<text").count(), svg.matches("</text>").count());
}
