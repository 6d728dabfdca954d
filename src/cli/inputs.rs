//! Flags that say how to read the inputs (format, EXR texture layout); shared by commands that
//! read frames.

use crate::error::{Error, Result};
use crate::source::vat::VatOptions;
use crate::source::{Format, InputOptions};

#[derive(Debug, Clone, clap::Args)]
pub struct InputArgs {
    /// Input format: obj, pc2, mdd, exr or abc (default: from the file's content).
    #[arg(long)]
    pub format: Option<String>,
    /// EXR: the layer holding positions as R, G, B (default: "P", else the first).
    #[arg(long)]
    pub layer: Option<String>,
    /// EXR: texels are normalised to 0..1; positions are MIN + texel × (MAX − MIN).
    #[arg(long, num_args = 2, value_names = ["MIN", "MAX"], allow_negative_numbers = true)]
    pub vat_bounds: Option<Vec<f32>>,
    /// EXR: frames in the texture (default: header attribute, else height / rows per frame).
    #[arg(long)]
    pub vat_frames: Option<usize>,
    /// EXR: texture rows per frame (default: header attribute, else ceil(vertices / width)).
    #[arg(long)]
    pub vat_rows_per_frame: Option<usize>,
    /// Alembic: the mesh object to read, e.g. /Tube/Tube (default: the only animated mesh).
    /// `segment` also takes `--prim PATH`, as for a USD stage.
    #[arg(long, value_name = "PATH")]
    pub object: Option<String>,
    /// USD stage or Alembic archive: every mesh that moves (skinned, animated points or animated
    /// transforms) as one character, in world space; parts may cross meshes (a hat on a head).
    #[arg(long)]
    pub together: bool,
}

impl InputArgs {
    pub fn options(&self) -> Result<InputOptions> {
        let format = self.format.as_deref().map(Format::parse).transpose()?;
        let bounds = match self.vat_bounds.as_deref() {
            None => None,
            Some(&[lo, hi]) if lo.is_finite() && hi.is_finite() && lo < hi => Some((lo, hi)),
            Some(v) => {
                let given: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                return Err(Error::msg(format!(
                    "--vat-bounds {}: need two finite numbers MIN < MAX",
                    given.join(" ")
                )));
            }
        };
        Ok(InputOptions {
            format,
            vat: VatOptions {
                layer: self.layer.clone(),
                bounds,
                frames: self.vat_frames,
                rows_per_frame: self.vat_rows_per_frame,
            },
            object: self.object.clone(),
            together: self.together,
            faces: None,
        })
    }
}
