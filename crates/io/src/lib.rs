//! mesomix-io
