//! Saving and loading a bank in safetensors format (the weights, and for a
//! checkpoint both Adam moments and the step count).

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensorError, SafeTensors, TensorView, View};

use super::part::Buf;
use super::{Bank, BankConfig, BankError};

const FORMAT: &str = "lpopl-bank-v1";

impl Bank {
    fn metadata(&self, full: bool) -> HashMap<String, String> {
        let hidden: Vec<String> = self.cfg.hidden.iter().map(|h| h.to_string()).collect();
        let mut md = HashMap::new();
        md.insert("format".into(), FORMAT.into());
        md.insert("k".into(), self.k.to_string());
        md.insert("n_in".into(), self.n_in.to_string());
        md.insert("n_out".into(), self.n_out.to_string());
        md.insert("hidden".into(), hidden.join(","));
        if full {
            md.insert("adam_step".into(), self.step.to_string());
        }
        md
    }

    fn tensors(&self, full: bool) -> Vec<(String, Vec<usize>, Vec<u8>)> {
        let widths = self.widths();
        let mut bufs = vec![Buf::Params];
        if full {
            bufs.extend([Buf::AdamM, Buf::AdamV]);
        }
        let mut named: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
        for &which in &bufs {
            let prefix = match which {
                Buf::Params => "",
                Buf::AdamM => "adam_m.",
                Buf::AdamV => "adam_v.",
            };
            for l in 0..widths.len() - 1 {
                let (w, b) = self.export_layer(which, l);
                let to_bytes = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect();
                named.push((
                    format!("{prefix}layer{l}.weight"),
                    vec![self.k, widths[l], widths[l + 1]],
                    to_bytes(&w),
                ));
                named.push((
                    format!("{prefix}layer{l}.bias"),
                    vec![self.k, widths[l + 1]],
                    to_bytes(&b),
                ));
            }
        }
        named
    }

    /// Serialises to a file at `path`, or to bytes when `path` is None.
    fn serialize(&self, path: Option<&Path>, full: bool) -> Result<Vec<u8>, BankError> {
        let named = self.tensors(full);
        let shown = path.unwrap_or(Path::new("<memory>"));
        let mut views = Vec::with_capacity(named.len());
        for (name, shape, bytes) in &named {
            let view = TensorView::new(Dtype::F32, shape.clone(), bytes).map_err(|source| {
                BankError::Format {
                    path: shown.to_path_buf(),
                    cause: source,
                }
            })?;
            views.push((name.clone(), view));
        }
        let md = Some(self.metadata(full));
        let done = match path {
            Some(path) => safetensors::serialize_to_file(views, &md, path).map(|()| Vec::new()),
            None => safetensors::serialize(views, &md),
        };
        done.map_err(|source| match source {
            SafeTensorError::IoError(source) => BankError::Io {
                path: shown.to_path_buf(),
                cause: source,
            },
            source => BankError::Format {
                path: shown.to_path_buf(),
                cause: source,
            },
        })
    }

    fn write(&self, path: &Path, full: bool) -> Result<(), BankError> {
        self.serialize(Some(path), full).map(drop)
    }

    /// The bytes [`Bank::save_full`] would write (weights, Adam state and step).
    pub fn to_bytes_full(&self) -> Result<Vec<u8>, BankError> {
        self.serialize(None, true)
    }

    /// Like [`Bank::load_weights`] from bytes written by [`Bank::to_bytes_full`].
    pub fn load_weights_from_bytes(&mut self, bytes: &[u8]) -> Result<(), BankError> {
        let path = Path::new("<checkpoint>");
        let (st, md) = parse(path, bytes)?;
        self.read_tensors(path, &st, &md)
    }

    /// Writes the weights to `path` in safetensors format: tensors
    /// `layer{l}.weight` `[k, in, out]` and `layer{l}.bias` `[k, out]`, metadata
    /// `k`, `n_in`, `n_out`, `hidden` (comma-separated).
    pub fn save(&self, path: &Path) -> Result<(), BankError> {
        self.write(path, false)
    }

    /// Like [`Bank::save`], plus the Adam moments (`adam_m.…`, `adam_v.…`) and the
    /// step count (`adam_step`), so that training can resume exactly.
    pub fn save_full(&self, path: &Path) -> Result<(), BankError> {
        self.write(path, true)
    }

    /// Reads a bank written by [`Bank::save`] or [`Bank::save_full`]. The
    /// architecture (k, widths) comes from the file and replaces `cfg.hidden`; the
    /// optimiser settings and threads come from `cfg`. Adam state is restored when
    /// the file has it.
    pub fn load(path: &Path, mut cfg: BankConfig) -> Result<Bank, BankError> {
        let bytes = read_file(path)?;
        let (st, md) = parse(path, &bytes)?;
        let get = |key: &str| -> Result<&String, BankError> {
            md.get(key).ok_or_else(|| BankError::Metadata {
                path: path.to_path_buf(),
                detail: format!("no `{key}` entry"),
            })
        };
        let num = |key: &str| -> Result<usize, BankError> {
            get(key)?.parse().map_err(|_| BankError::Metadata {
                path: path.to_path_buf(),
                detail: format!("`{key}` is not a number"),
            })
        };
        if get("format")? != FORMAT {
            return Err(BankError::Metadata {
                path: path.to_path_buf(),
                detail: format!("format is not `{FORMAT}`"),
            });
        }
        let (k, n_in, n_out) = (num("k")?, num("n_in")?, num("n_out")?);
        let hidden: Result<Vec<usize>, _> = get("hidden")?
            .split(',')
            .map(|s| s.trim().parse::<usize>())
            .collect();
        cfg.hidden = hidden.map_err(|_| BankError::Metadata {
            path: path.to_path_buf(),
            detail: "`hidden` is not a comma-separated list of widths".into(),
        })?;
        let mut bank = Bank::new(cfg, k, n_in, n_out, 0).map_err(|e| BankError::Metadata {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        bank.read_tensors(path, &st, &md)?;
        Ok(bank)
    }

    /// Replaces this bank's weights (and Adam state if present) by those in `path`,
    /// which must have this bank's shape.
    pub fn load_weights(&mut self, path: &Path) -> Result<(), BankError> {
        let bytes = read_file(path)?;
        let (st, md) = parse(path, &bytes)?;
        self.read_tensors(path, &st, &md)
    }

    fn read_tensors(
        &mut self,
        path: &Path,
        st: &SafeTensors<'_>,
        md: &HashMap<String, String>,
    ) -> Result<(), BankError> {
        let widths = self.widths();
        let has_adam = md.contains_key("adam_step");
        let mut bufs = vec![(Buf::Params, "")];
        if has_adam {
            bufs.extend([(Buf::AdamM, "adam_m."), (Buf::AdamV, "adam_v.")]);
        }
        // Read everything first so that a failure leaves the bank untouched.
        let mut loaded = Vec::new();
        for &(which, prefix) in &bufs {
            for l in 0..widths.len() - 1 {
                let w = read_tensor(
                    path,
                    st,
                    &format!("{prefix}layer{l}.weight"),
                    &[self.k, widths[l], widths[l + 1]],
                )?;
                let b = read_tensor(
                    path,
                    st,
                    &format!("{prefix}layer{l}.bias"),
                    &[self.k, widths[l + 1]],
                )?;
                loaded.push((which, l, w, b));
            }
        }
        let step = if has_adam {
            md["adam_step"].parse().map_err(|_| BankError::Metadata {
                path: path.to_path_buf(),
                detail: "`adam_step` is not a number".into(),
            })?
        } else {
            self.step
        };
        for (which, l, w, b) in loaded {
            self.import_layer(which, l, &w, &b);
        }
        self.step = step;
        Ok(())
    }
}

fn read_file(path: &Path) -> Result<Vec<u8>, BankError> {
    std::fs::read(path).map_err(|source| BankError::Io {
        path: path.to_path_buf(),
        cause: source,
    })
}

fn parse<'a>(
    path: &Path,
    bytes: &'a [u8],
) -> Result<(SafeTensors<'a>, HashMap<String, String>), BankError> {
    let format = |source| BankError::Format {
        path: path.to_path_buf(),
        cause: source,
    };
    let (_, meta) = SafeTensors::read_metadata(bytes).map_err(format)?;
    let md = meta.metadata().clone().ok_or_else(|| BankError::Metadata {
        path: path.to_path_buf(),
        detail: "the file has no metadata".into(),
    })?;
    let st = SafeTensors::deserialize(bytes).map_err(format)?;
    Ok((st, md))
}

fn read_tensor(
    path: &Path,
    st: &SafeTensors<'_>,
    name: &str,
    shape: &[usize],
) -> Result<Vec<f32>, BankError> {
    let view = st.tensor(name).map_err(|_| BankError::MissingTensor {
        path: path.to_path_buf(),
        tensor: name.to_string(),
    })?;
    if view.dtype() != Dtype::F32 {
        return Err(BankError::Metadata {
            path: path.to_path_buf(),
            detail: format!("`{name}` has dtype {:?}, expected F32", view.dtype()),
        });
    }
    if View::shape(&view) != shape {
        return Err(BankError::Shape {
            path: path.to_path_buf(),
            what: name.to_string(),
            expected: shape.to_vec(),
            found: View::shape(&view).to_vec(),
        });
    }
    Ok(view
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}
