apiVersion: v1
kind: Service
metadata:
  name: lensroom
  labels:
    app.kubernetes.io/name: lensroom
spec:
  selector:
    app.kubernetes.io/name: lensroom
  ports:
    - name: http
      port: 8610
      targetPort: http
