# The journal (every acknowledged input) and the shader cache; back it up like any record.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: lensroom-state
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 10Gi
