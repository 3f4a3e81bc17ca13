//! Buffered RTDE package I/O over tokio streams (after mini-redis's `connection.rs`).
//!
//! [`PackageReader::read_package`] returns `Ok(None)` on a clean EOF between packages and
//! [`ProtocolError::TornFrame`] when EOF cuts a package; [`PackageWriter`] writes each package
//! with one `write_all` and flushes it.

use super::package::{self, Reply, Request};
use super::ProtocolError;
use crate::drivers::Error;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

/// Reads whole packages from a stream.
#[derive(Debug)]
pub struct PackageReader<R> {
    stream: R,
    buf: Vec<u8>,
    start: usize,
    /// Bytes of the package last lent out by [`Self::read_package_ref`], dropped on the next read.
    lent: usize,
}

impl<R: AsyncRead + Unpin> PackageReader<R> {
    /// Wraps a stream.
    pub fn new(stream: R) -> Self {
        Self {
            stream,
            buf: Vec::with_capacity(8192),
            start: 0,
            lent: 0,
        }
    }

    /// The next whole package (header included), `None` at a clean EOF.
    pub async fn read_package(&mut self) -> Result<Option<Vec<u8>>, Error> {
        Ok(self.read_package_ref().await?.map(<[u8]>::to_vec))
    }

    /// The next whole package (header included) borrowed from the read buffer, `None` at a
    /// clean EOF. Allocates nothing once the buffer has grown: the receive loops use it at the
    /// controller's rate.
    pub async fn read_package_ref(&mut self) -> Result<Option<&[u8]>, Error> {
        self.start += std::mem::take(&mut self.lent);
        if self.start == self.buf.len() {
            self.buf.clear();
            self.start = 0;
        } else if self.start > 4096 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        let n = loop {
            if let Some(n) = package::check(&self.buf[self.start..])? {
                break n;
            }
            if self.buf.capacity() - self.buf.len() < 4096 {
                self.buf.reserve(8192);
            }
            if self.stream.read_buf(&mut self.buf).await? == 0 {
                return if self.start == self.buf.len() {
                    Ok(None)
                } else {
                    Err(ProtocolError::TornFrame.into())
                };
            }
        };
        self.lent = n;
        Ok(Some(&self.buf[self.start..self.start + n]))
    }

    /// Whether bytes of a next package are already buffered.
    pub fn has_buffered(&self) -> bool {
        self.start + self.lent < self.buf.len()
    }

    /// The next request (server side).
    pub async fn read_request(&mut self) -> Result<Option<Request>, Error> {
        match self.read_package().await? {
            Some(p) => Ok(Some(Request::decode(&p)?)),
            None => Ok(None),
        }
    }

    /// The next reply (client side).
    pub async fn read_reply(&mut self) -> Result<Option<Reply>, Error> {
        match self.read_package().await? {
            Some(p) => Ok(Some(Reply::decode(&p)?)),
            None => Ok(None),
        }
    }
}

/// Writes packages to a stream.
#[derive(Debug)]
pub struct PackageWriter<W> {
    stream: W,
}

impl<W: AsyncWrite + Unpin> PackageWriter<W> {
    /// Wraps a stream.
    pub fn new(stream: W) -> Self {
        Self { stream }
    }

    /// Writes one encoded package and flushes.
    pub async fn write_bytes(&mut self, pkg: &[u8]) -> Result<(), Error> {
        self.stream.write_all(pkg).await?;
        self.stream.flush().await?;
        Ok(())
    }

    /// Writes a request.
    pub async fn write_request(&mut self, r: &Request) -> Result<(), Error> {
        self.write_bytes(&r.encode()?).await
    }

    /// Writes a reply.
    pub async fn write_reply(&mut self, r: &Reply) -> Result<(), Error> {
        self.write_bytes(&r.encode()?).await
    }

    /// Shuts the write half down.
    pub async fn shutdown(&mut self) -> Result<(), Error> {
        self.stream.shutdown().await?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn clean_eof_torn_frame_and_split_reads() {
        let a = Request::Start.encode().unwrap();
        let b = Request::RequestProtocolVersion { version: 2 }
            .encode()
            .unwrap();
        let mut bytes = a.clone();
        bytes.extend_from_slice(&b);
        // One byte at a time.
        let (mut tx, rx) = tokio::io::duplex(1);
        let mut r = PackageReader::new(rx);
        let w = tokio::spawn(async move {
            tx.write_all(&bytes).await.unwrap();
        });
        assert_eq!(r.read_request().await.unwrap(), Some(Request::Start));
        assert_eq!(
            r.read_request().await.unwrap(),
            Some(Request::RequestProtocolVersion { version: 2 })
        );
        w.await.unwrap();
        assert_eq!(r.read_package().await.unwrap(), None);

        // Borrowed reads: two packages in one read, the second still buffered after the first.
        let mut two = Request::Start.encode().unwrap();
        two.extend_from_slice(&Request::Pause.encode().unwrap());
        let mut r = PackageReader::new(&two[..]);
        assert_eq!(r.read_package_ref().await.unwrap(), Some(&two[..3]));
        assert!(r.has_buffered());
        assert_eq!(r.read_package_ref().await.unwrap(), Some(&two[3..]));
        assert!(!r.has_buffered());
        assert_eq!(r.read_package_ref().await.unwrap(), None);

        let mut r = PackageReader::new(&b[..4]);
        assert!(matches!(
            r.read_package().await,
            Err(Error::Protocol(ProtocolError::TornFrame))
        ));
        let mut r = PackageReader::new(&[0u8, 1, 0][..]);
        assert!(matches!(
            r.read_package().await,
            Err(Error::Protocol(ProtocolError::BadSize { size: 1 }))
        ));
    }
}
