//! Which hardware runs the model: ONNX Runtime's execution providers,
//! tried at start-up in the order TensorRT, CUDA, CPU (a Jetson Orin runs
//! TensorRT; the PyPI CPU wheel has only the CPU). A provider that cannot
//! be had is skipped with its reason (not in this build of ONNX Runtime,
//! or its library failed to load), and the choice is said in the log.
//! Never downloads a provider's library; never fails for want of one.

use ort::ep::ExecutionProvider;
use ort::session::builder::SessionBuilder;

/// An execution provider GUARD knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Provider {
    /// NVIDIA TensorRT.
    TensorRt,
    /// NVIDIA CUDA.
    Cuda,
    /// ONNX Runtime's own CPU kernels, always there.
    Cpu,
}

impl Provider {
    /// The order tried when accelerators are wanted.
    pub const ORDER: [Provider; 3] = [Provider::TensorRt, Provider::Cuda, Provider::Cpu];

    /// Its name in the log.
    pub fn name(self) -> &'static str {
        match self {
            Provider::TensorRt => "TensorRT",
            Provider::Cuda => "CUDA",
            Provider::Cpu => "CPU",
        }
    }
}

/// What was chosen, and why each provider before it was not.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Choice {
    /// The provider that runs the model (ONNX Runtime gives the nodes it
    /// cannot run to the next one registered, the CPU last).
    pub chosen: Provider,
    /// The providers tried before it and why they could not be had.
    pub skipped: Vec<(Provider, String)>,
}

impl std::fmt::Display for Choice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.chosen.name())?;
        if !self.skipped.is_empty() {
            let why: Vec<String> = self
                .skipped
                .iter()
                .map(|(p, r)| format!("{}: {r}", p.name()))
                .collect();
            write!(f, " ({})", why.join("; "))?;
        }
        Ok(())
    }
}

fn try_one<E: ExecutionProvider>(ep: E, b: &mut SessionBuilder) -> Result<(), String> {
    match E::is_available() {
        Ok(true) => {}
        Ok(false) => return Err("not in this build of ONNX Runtime".into()),
        Err(e) => return Err(e.to_string()),
    }
    ep.register(b).map_err(|e| format!("failed to load: {e}"))
}

/// Registers the first of `wanted` that can be had (and those after it,
/// as fall-backs for what it cannot run); the CPU when none can.
pub(crate) fn register(b: &mut SessionBuilder, wanted: &[Provider]) -> Choice {
    let mut skipped = Vec::new();
    let mut chosen = None;
    for &p in wanted {
        let got = match p {
            Provider::TensorRt => try_one(ort::ep::TensorRT::default(), b),
            Provider::Cuda => try_one(ort::ep::CUDA::default(), b),
            Provider::Cpu => Ok(()),
        };
        match got {
            Ok(()) => {
                chosen.get_or_insert(p);
                if p == Provider::Cpu {
                    break;
                }
            }
            Err(reason) if chosen.is_none() => skipped.push((p, reason)),
            Err(_) => {}
        }
    }
    Choice {
        chosen: chosen.unwrap_or(Provider::Cpu),
        skipped,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_choice_names_what_was_skipped_and_why() {
        let c = Choice {
            chosen: Provider::Cpu,
            skipped: vec![
                (
                    Provider::TensorRt,
                    "not in this build of ONNX Runtime".into(),
                ),
                (Provider::Cuda, "failed to load: libcudart.so.12".into()),
            ],
        };
        assert_eq!(
            c.to_string(),
            "CPU (TensorRT: not in this build of ONNX Runtime; CUDA: failed to load: libcudart.so.12)"
        );
        let c = Choice {
            chosen: Provider::TensorRt,
            skipped: vec![],
        };
        assert_eq!(c.to_string(), "TensorRT");
    }
}
