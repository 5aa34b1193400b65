//! What `fluid-morph render` draws (always built, so the command line takes its defaults
//! from here whatever the features).

/// What to render.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Frames in the contact sheet (laid out 4 across).
    pub sheet_frames: u32,
    /// Width of the animated GIF (pixels; its height keeps the aspect).
    pub gif_width: u32,
    /// Also draw the source control particles (from `DIR/control/`), in orange.
    pub control: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 800,
            height: 450,
            sheet_frames: 8,
            gif_width: 400,
            control: false,
        }
    }
}
