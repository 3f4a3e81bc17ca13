//! # perception: Co-AD anomaly detection
//!
//! Owns shelf rendering, product localisation, the `ConceptEncoder` trait and its encoders
//! (colour histogram, ViT-AE, ViT-CM, ViT-CM-DWT), the Haar DWT, the outlier rules
//! (row-wise pairwise-distance sum + boxplot rule, agglomerative clustering) and evaluation.
//!
//! May depend on: image and ML crates only. It reports what it found in its own types
//! (rows, boxes, per-item scores, the flagged item); the pipeline turns those into KB facts.

pub mod cli;
pub mod outlier;
