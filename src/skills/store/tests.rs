//! Tests of the store skills on the kinematic mock.
